# A program that ignores SIGINT beside a well-behaved node: shows shutdown escalation.
#   ctroad launch launch/demo_stubborn.yaml sigint_timeout_s:=2
args:
  sigint_timeout_s: 30
shutdown: {sigint_timeout_s: $(arg sigint_timeout_s), sigterm_timeout_s: 5}
nodes:
  - name: stubborn
    module: ctroad.nodes.demo_stubborn
    joins_bus: false          # not a ctroad Node: never reports ready
  - name: sink
    module: ctroad.nodes.demo_sink
