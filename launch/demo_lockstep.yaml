# Deterministic run of the test graph: simulated time in 1 ms ticks, 400 ticks, then stop.
# The source holds each tick until the sink's answer is back, so every run is the same.
#   ctroad launch launch/demo_lockstep.yaml out:=/tmp/lockstep.txt
args:
  out: {doc: "file the sink writes (seq value clock_ns per line)"}
  seed: 7
clock: {mode: lockstep, tick_ns: 1000000, ticks: 400}
include:
  - file: demo_graph.yaml
    args: {out: $(arg out), seed: $(arg seed), rate_hz: 500, gain: 3.0, answers: true}
