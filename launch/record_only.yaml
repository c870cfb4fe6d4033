# A graph with only a recorder: tests and benchmarks publish onto its bus (ctroad bag play).
#   ctroad launch launch/record_only.yaml bag:=/tmp/replayed.mcap
args:
  bag: {doc: "the .mcap file the recorder writes"}
  compression: {default_from: ctroad.nodes.recorder}

nodes:
  - name: recorder
    module: ctroad.nodes.recorder
    params:
      out: $(arg bag)
      compression: $(arg compression)
      # what a replay adds, not what the graph itself says about its nodes
      exclude: [/rt/clock_ack, /rt/heartbeat, /rt/log, /rt/params, /rt/ready, /rt/start]
