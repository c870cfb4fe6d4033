# The runtime's test graph (source → relay → sink) with a recorder writing every topic
# (and, as metadata, this file, its arguments' values and the source's seed).
#   ctroad launch launch/record_demo.yaml bag:=/tmp/demo.mcap rate_hz:=1000
args:
  bag: {doc: "the .mcap file the recorder writes"}
  rate_hz: 100
  count: 0
  payload_bytes: 16
  seed: 0
  compression: {default_from: ctroad.nodes.recorder}
  flush_period_s: {default_from: ctroad.nodes.recorder}
nodes:
  - name: recorder
    module: ctroad.nodes.recorder
    params:
      out: $(arg bag)
      compression: $(arg compression)
      flush_period_s: $(arg flush_period_s)
include:
  - file: demo_graph.yaml
    args: {rate_hz: $(arg rate_hz), count: $(arg count), payload_bytes: $(arg payload_bytes), seed: $(arg seed)}
