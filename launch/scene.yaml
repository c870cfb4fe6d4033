# The paper's pass test on one scene as a process graph: input -> playback -> global
# planner -> local planners (waist, then both arms) -> playback, the renderer, and the
# recorder (into <out>/run.mcap). Stops by itself at the finish line or the time limit and
# leaves summary.json, video.mp4, contact_sheet.png and run.mcap in `out` (default
# runs/<timestamp>, chosen by playback).
#   ctroad launch launch/scene.yaml scene:=C [queue_size:=N] [seed:=S] [planner:=NAME]
#       [clock:=wall|lockstep] [out:=DIR] [record:=false] [input:=none await_cmd:=false]
#       [skeleton:=deepmimic_humanoid] [viewer:=foxglove port:=8765]
# (`ctroad launch launch/scene.yaml --show-args` lists every argument with its default.)
# An argument passed to a node as it is takes that node's declared default (default_from).
# scene_a.yaml ... scene_d.yaml are this file with the scene chosen; interactive.yaml is
# this file with the browser viewer driving; avatars.yaml runs it once per avatar of a scene
# with several, each in its namespace ($(ns): the avatar's name).
args:
  scene: {doc: "A, B, C, D or a scene file"}
  queue_size: {default_from: ctroad.nodes.playback}
  seed: {default_from: ctroad.nodes.playback}
  planner: {default_from: ctroad.nodes.playback}
  params: {default_from: ctroad.nodes.playback}
  skeleton: {default_from: ctroad.nodes.playback}
  out: {default_from: ctroad.nodes.playback}
  clock: {default: wall, doc: "wall | lockstep (deterministic: commits what `ctroad run` commits)"}
  input: {default_from: "ctroad.nodes.input:mode", doc: "pass_test | script (with script:=FILE) | none (ctroad teleop drives)"}
  script: {default_from: ctroad.nodes.input}
  await_cmd: {default_from: ctroad.nodes.playback}
  live_fps: {default_from: ctroad.nodes.renderer}
  live_shading: {default_from: ctroad.nodes.renderer}
  video: {default_from: ctroad.nodes.renderer}
  renderer: {default: true, doc: "start the renderer (false: no video, no live pictures, one process less)"}
  width: {default_from: ctroad.nodes.renderer}
  height: {default_from: ctroad.nodes.renderer}
  record: {default: true, doc: "write every message into <out>/run.mcap"}
  viewer: {default: false, choices: [false, true, foxglove],
           doc: "true: the browser viewer drives instead of the input node; foxglove: Foxglove watches live"}
  port: {default_from: ctroad.nodes.viewer, doc: "the viewer's port: the browser viewer's HTTP, Foxglove's WebSocket (0 picks a free one)"}
  endless: {default_from: ctroad.nodes.playback}
  avatars: {default_from: ctroad.nodes.playback}
clock: {mode: $(arg clock), tick_ns: 33333333}
shutdown: {sigint_timeout_s: 180, sigterm_timeout_s: 5}
nodes:
  - name: input
    unless: $(arg viewer) == true
    module: ctroad.nodes.input
    params: {mode: $(arg input), script: $(arg script), params: $(arg params)}
  - name: viewer
    if: $(arg viewer) == true
    module: ctroad.nodes.viewer
    params: {port: $(arg port)}
  - name: foxglove
    if: $(arg viewer) == foxglove
    module: ctroad.nodes.foxglove
    params: {port: $(arg port)}
  - name: playback
    module: ctroad.nodes.playback
    required: true
    params: {scene: $(arg scene), avatar: $(ns), avatars: $(arg avatars), queue_size: $(arg queue_size),
             seed: $(arg seed), planner: $(arg planner), params: $(arg params), skeleton: $(arg skeleton),
             out: $(arg out), await_cmd: $(arg await_cmd), endless: $(arg endless)}
  - name: global_planner
    module: ctroad.nodes.global_planner
    respawn: {delay_s: 0.2, max: 5}
    params: {scene: $(arg scene), avatar: $(ns), params: $(arg params), skeleton: $(arg skeleton)}
  - name: planner_waist
    module: ctroad.nodes.local_planner
    respawn: {delay_s: 0.2, max: 5}
    params: {scene: $(arg scene), avatar: $(ns), group: waist, planner: $(arg planner), seed: $(arg seed),
             params: $(arg params), skeleton: $(arg skeleton)}
  - name: planner_hl
    module: ctroad.nodes.local_planner
    respawn: {delay_s: 0.2, max: 5}
    params: {scene: $(arg scene), avatar: $(ns), group: hl, planner: $(arg planner), seed: $(arg seed),
             params: $(arg params), skeleton: $(arg skeleton)}
  - name: planner_hr
    module: ctroad.nodes.local_planner
    respawn: {delay_s: 0.2, max: 5}
    params: {scene: $(arg scene), avatar: $(ns), group: hr, planner: $(arg planner), seed: $(arg seed),
             params: $(arg params), skeleton: $(arg skeleton)}
  - name: renderer
    if: $(arg renderer)
    module: ctroad.nodes.renderer
    env: {LP_NUM_THREADS: "1"}
    params: {live_fps: $(arg live_fps), live_shading: $(arg live_shading), video: $(arg video), width: $(arg width),
             height: $(arg height), avatar: $(ns)}
  - name: recorder
    if: $(arg record)
    module: ctroad.nodes.recorder
    # A respawned recorder writes run.1.mcap, ... beside run.mcap (never over it).
    respawn: {delay_s: 0.2, max: 3}
    # The run folder comes from /scene (playback's choice) when out is empty. /render/frame
    # (the live JPEGs) is left out: it is most of the bytes, and `ctroad render run.mcap`
    # draws the pictures again from /avatar/state. The launch arguments and the seeds are
    # the launcher's (written as metadata).
    params: {out_dir: $(arg out), file_name: run.mcap, exclude: [/rt/clock_ack, /render/frame]}
