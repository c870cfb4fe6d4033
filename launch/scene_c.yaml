# The paper's pass test on scene C as a process graph; stops by itself at the end and
# leaves video.mp4, contact_sheet.png, summary.json and run.mcap in `out` (default runs/<timestamp>).
#   ctroad launch launch/scene_c.yaml [queue_size:=5] [seed:=0] [planner:=ctroadmap] [clock:=wall|lockstep] [out:=DIR] [record:=false]
args:
  queue_size: 5
  seed: 0
  planner: ctroadmap
  clock: wall
  out: ""
  live_fps: 15.0
  video: true
  width: 640
  height: 480
  record: true
clock: {mode: $(arg clock), tick_ns: 33333333}
shutdown: {sigint_timeout_s: 180, sigterm_timeout_s: 5}
include:
  - file: pipeline.yaml
    args: {scene: C, queue_size: $(arg queue_size), seed: $(arg seed), planner: $(arg planner),
           out: $(arg out), live_fps: $(arg live_fps), video: $(arg video), width: $(arg width),
           height: $(arg height), record: $(arg record)}
