# The test graph in lockstep, with time following an outside clock: the launcher ticks
# only up to the log time `ctroad bag play` publishes on /bag/clock.
#   ctroad launch launch/demo_follow.yaml out:=/tmp/follow.txt   (then: ctroad bag play FILE)
args:
  out: {doc: "file the sink writes (seq value clock_ns per line)"}
clock: {mode: lockstep, tick_ns: 1000000, follow: /bag/clock}
include:
  - file: demo_graph.yaml
    args: {out: $(arg out), rate_hz: 500, answers: true}
