# A node that ignores SIGINT beside a well-behaved one: shows shutdown escalation.
args:
  sigint_timeout_s: 30
shutdown: {sigint_timeout_s: $(arg sigint_timeout_s), sigterm_timeout_s: 5}
nodes:
  - name: stubborn
    module: ctroad.nodes.demo_stubborn
  - name: sink
    module: ctroad.nodes.demo_sink
