# Drive the avatar live from a browser: scene.yaml with the viewer (which serves the page
# and publishes the keys on /cmd) instead of the scripted input node, and no finish line.
#   ctroad launch launch/interactive.yaml [scene:=C] [queue_size:=5] [planner:=ctroadmap] [port:=8765]
# It prints "open http://127.0.0.1:PORT/"; closing the page stops nothing, Ctrl-C stops all.
# Every argument of scene.yaml works here too (record:=true keeps a log of the session).
args:
  scene: C
  # The renderer sustains 15 pictures a second beside the planners on 2 vCPUs (Lambert
  # shading, the lean pass), but the viewer forwarding 15 a second to the browser made a
  # key press take ~40 ms longer to move the avatar (benchmarks/viewer_bench.py, 10 vs
  # 15 side by side twice: key to state p50 63/51 ms vs 100/92 ms): 10 keeps it quick.
  live_fps: 10.0
  video: false
  record: false
shutdown: {sigint_timeout_s: 15, sigterm_timeout_s: 3}
include:
  - file: scene.yaml
    forward: true
    args: {viewer: true, endless: true, await_cmd: false}
