# The runtime's test graph: source → relay → sink.
#   ctroad launch launch/demo_graph.yaml rate_hz:=1000 count:=10000 out:=/tmp/sink.txt
args:
  rate_hz: 100
  count: 0
  out: ""
  gain: 1.0
  seed: 0
  payload_bytes: 16
  answers: {default: false, doc: "sink answers each sample and the source holds lockstep time for it"}
nodes:
  - name: sink
    module: ctroad.nodes.demo_sink
    params: {out: $(arg out), expect: $(arg count), ack: $(arg answers)}
  - name: relay
    module: ctroad.nodes.demo_relay
    respawn: {delay_s: 0.2, max: 3}
  - name: source
    module: ctroad.nodes.demo_source
    params:
      rate_hz: $(arg rate_hz)
      count: $(arg count)
      gain: $(arg gain)
      seed: $(arg seed)
      payload_bytes: $(arg payload_bytes)
      hold_for_ack: $(arg answers)
