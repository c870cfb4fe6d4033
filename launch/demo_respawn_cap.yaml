# The runtime's test graph with a relay that crashes after every 30 samples and is
# respawned at most twice: once the cap is used up the launch ends by itself, exit 1.
#   ctroad launch launch/demo_respawn_cap.yaml
nodes:
  - name: sink
    module: ctroad.nodes.demo_sink
  - name: relay
    module: ctroad.nodes.demo_relay
    params: {crash_after: 30}
    respawn: {delay_s: 0.1, max: 2}
  - name: source
    module: ctroad.nodes.demo_source
    params: {rate_hz: 300.0}
