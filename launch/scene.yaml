# The paper's pass test on one scene as a process graph: input -> playback -> global
# planner -> local planners (waist, then both arms) -> playback, the renderer, and the
# recorder (into <out>/run.mcap). Stops by itself at the finish line or the time limit and
# leaves summary.json, video.mp4, contact_sheet.png and run.mcap in `out` (default
# runs/<timestamp>, chosen by playback).
#   ctroad launch launch/scene.yaml scene:=C [queue_size:=5] [seed:=0] [planner:=ctroadmap]
#       [clock:=wall|lockstep] [out:=DIR] [record:=false] [input:=none await_cmd:=false]
#       [skeleton:=deepmimic_humanoid] [viewer:=foxglove port:=8765]
# scene_a.yaml ... scene_d.yaml are this file with the scene chosen; interactive.yaml is
# this file with the browser viewer driving; avatars.yaml runs it once per avatar of a scene
# with several, each in its namespace ($(ns): the avatar's name).
args:
  scene: {doc: "A, B, C, D or a scene file"}
  queue_size: 5
  seed: 0
  planner: ctroadmap
  params: {default: "", doc: "parameter overrides, NAME=VALUE items separated by spaces or ';'"}
  skeleton: {default: "", doc: "the avatar: bundled, an imported humanoid in scenes/avatars (deepmimic_humanoid) or a skeleton / bone-map file (default: params' skeleton, bundled)"}
  out: ""
  clock: {default: wall, doc: "wall | lockstep (deterministic: commits what `ctroad run` commits)"}
  input: {default: pass_test, doc: "pass_test | script (with script:=FILE) | none (ctroad teleop drives)"}
  script: ""
  await_cmd: {default: true, doc: "lockstep: hold each frame until the input node answered it"}
  live_fps: 15.0
  live_shading: {default: lambert, doc: "the live pictures' shading: lambert (half the cost) or pbr (as the video)"}
  video: true
  renderer: {default: true, doc: "start the renderer (false: no video, no live pictures, one process less)"}
  width: 640
  height: 480
  record: {default: true, doc: "write every message into <out>/run.mcap"}
  viewer: {default: false, choices: [false, true, foxglove],
           doc: "true: the browser viewer drives instead of the input node; foxglove: Foxglove watches live"}
  port: {default: 8765, doc: "the viewer's port: the browser viewer's HTTP, Foxglove's WebSocket (0 picks a free one)"}
  endless: {default: false, doc: "no finish line and no time limit (interactive use)"}
  avatars: {default: "", doc: "a scene with several avatars (avatars.yaml): every avatar the launch runs"}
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
