# The avatar pipeline as a process graph: input -> playback -> global planner ->
# local planners (waist, then both arms) -> playback, and the renderer.
# Included by scene_a.yaml ... scene_d.yaml, which choose the scene.
# The recorder writes the whole run to <out>/run.mcap (the run folder playback chose when
# out is empty); record:=false turns it off (the launch format has no conditional nodes,
# so the node stays but does nothing).
args:
  scene: {doc: "A, B, C, D or a scene file"}
  queue_size: 5
  seed: 0
  planner: ctroadmap
  params: ""
  out: ""
  input: {default: pass_test, doc: "pass_test | script (with script:=FILE) | none (ctroad teleop or a viewer drives)"}
  script: ""
  await_cmd: true
  live_fps: 15.0
  video: true
  width: 640
  height: 480
  record: true
nodes:
  - name: input
    module: ctroad.nodes.input
    params: {mode: $(arg input), script: $(arg script), params: $(arg params)}
  - name: playback
    module: ctroad.nodes.playback
    required: true
    params: {scene: $(arg scene), queue_size: $(arg queue_size), seed: $(arg seed), planner: $(arg planner),
             params: $(arg params), out: $(arg out), await_cmd: $(arg await_cmd)}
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
    params: {live_fps: $(arg live_fps), video: $(arg video), width: $(arg width), height: $(arg height)}
  - name: recorder
    module: ctroad.nodes.recorder
    # /render/frame (the live JPEGs) is left out: it is most of the bytes, and
    # `ctroad render run.mcap` draws the pictures again from /avatar/state.
    params: {enabled: $(arg record), out_dir: $(arg out), file_name: run.mcap,
             exclude: [/rt/clock_ack, /render/frame],
             launch_args: {scene: $(arg scene), queue_size: $(arg queue_size), seed: $(arg seed),
                           planner: $(arg planner), params: $(arg params), out: $(arg out),
                           input: $(arg input), script: $(arg script), await_cmd: $(arg await_cmd),
                           live_fps: $(arg live_fps), video: $(arg video), width: $(arg width),
                           height: $(arg height), record: $(arg record)},
             seeds: {playback: $(arg seed), planner_waist: $(arg seed), planner_hl: $(arg seed),
                     planner_hr: $(arg seed)}}
