# Drive the avatar live from a browser: the pipeline without the scripted input node,
# plus the viewer, which serves the page and publishes the keys on /cmd.
#   ctroad launch launch/interactive.yaml [scene:=C] [queue_size:=5] [planner:=ctroadmap] [port:=8765]
# It prints "open http://127.0.0.1:PORT/"; closing the page stops nothing, Ctrl-C stops all.
#
# The node list is pipeline.yaml's minus `input` (which would fight the viewer over
# /cmd): pipeline.yaml has no switch to leave it out, so keep the two in step.
# Playback ends a run at the finish line or the scene's time limit; until it has a
# parameter to keep going, it is not required here and respawns, so the walk starts
# again from the start (a fresh summary each time) and the graph stays up.
args:
  scene: C
  queue_size: 5
  seed: 0
  planner: ctroadmap
  params: ""
  out: ""
  port: 8765
  # Below what the renderer sustains (~85 ms a 640x480 picture on llvmpipe, 2 vCPUs):
  # its live timer catches up in bursts of the same picture when it falls behind.
  live_fps: 6.0
  width: 640
  height: 480
shutdown: {sigint_timeout_s: 15, sigterm_timeout_s: 3}
nodes:
  - name: viewer
    module: ctroad.nodes.viewer
    params: {port: $(arg port)}
  - name: playback
    module: ctroad.nodes.playback
    required: true
    params: {scene: $(arg scene), queue_size: $(arg queue_size), seed: $(arg seed), planner: $(arg planner),
             params: $(arg params), out: $(arg out), await_cmd: false, endless: true}
  - name: global_planner
    module: ctroad.nodes.global_planner
    respawn: {delay_s: 0.2, max: 5}
    params: {scene: $(arg scene), params: $(arg params)}
  - name: planner_waist
    module: ctroad.nodes.local_planner
    respawn: {delay_s: 0.2, max: 5}
    params: {scene: $(arg scene), group: waist, planner: $(arg planner), seed: $(arg seed), params: $(arg params)}
  - name: planner_hl
    module: ctroad.nodes.local_planner
    respawn: {delay_s: 0.2, max: 5}
    params: {scene: $(arg scene), group: hl, planner: $(arg planner), seed: $(arg seed), params: $(arg params)}
  - name: planner_hr
    module: ctroad.nodes.local_planner
    respawn: {delay_s: 0.2, max: 5}
    params: {scene: $(arg scene), group: hr, planner: $(arg planner), seed: $(arg seed), params: $(arg params)}
  - name: renderer
    module: ctroad.nodes.renderer
    env: {LP_NUM_THREADS: "1"}
    params: {live_fps: $(arg live_fps), video: false, width: $(arg width), height: $(arg height)}
