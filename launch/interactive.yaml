# Drive the avatar live from a browser: scene.yaml with the viewer (which serves the page
# and publishes the keys on /cmd) instead of the scripted input node, and no finish line.
#   ctroad launch launch/interactive.yaml [scene:=C] [queue_size:=N] [planner:=NAME] [port:=PORT]
# It prints "open http://127.0.0.1:PORT/"; closing the page stops nothing, Ctrl-C stops all.
# Every argument of scene.yaml works here too (record:=true keeps a log of the session).
args:
  scene: C
  # Fewer live pictures than scene.yaml's: every picture the viewer forwards to the
  # browser delays the keys on their way to the avatar (the README says how much).
  live_fps: 10.0
  video: false
  record: false
shutdown: {sigint_timeout_s: 15, sigterm_timeout_s: 3}
include:
  - file: scene.yaml
    forward: true
    args: {viewer: true, endless: true, await_cmd: false}
