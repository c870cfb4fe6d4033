# Every avatar of a scene with several, each its own pipeline: scene.yaml once per avatar,
# in namespace /<avatar> (its topics /<avatar>/cmd, /<avatar>/plan/..., its nodes
# <avatar>/playback, ...). Each playback publishes the key frames its avatar has committed
# on /avatars/track (graph-wide) and plans around the others'; with clock:=lockstep the
# graph commits exactly what `ctroad run SCENE` commits. One recorder logs every avatar's
# topics into <out>/run.mcap; each avatar's summary, video and contact sheet go into
# <out>/<avatar>, the world's summary (every avatar passed? how close did they come?) into
# <out>/summary.json (default out: runs/<timestamp>).
#   ctroad launch launch/avatars.yaml [scene:=scenes/avatars_crossing.yaml] [avatars:="a0 a1"]
#       [clock:=lockstep] [queue_size:=5] [video:=false] [out:=DIR] [viewer:=foxglove]
# Every argument of scene.yaml works here too, for every avatar.
args:
  scene: {default: scenes/avatars_corridor.yaml, doc: "a scene with avatars"}
  avatars: {default: "a0 a1", doc: "the scene's avatars, by name: one pipeline each, in namespace /<name>"}
  out: {default_from: ctroad.nodes.playback}
  record: {default: true, doc: "write every avatar's messages into <out>/run.mcap"}
  viewer: {default: false, choices: [false, true, foxglove],
           doc: "true: a browser viewer per avatar (give port:=0); foxglove: one Foxglove server for all"}
  port: {default: 8765, doc: "the viewer's port (0 picks a free one)"}
include:
  - file: scene.yaml
    ns: $(arg avatars)
    unless: $(arg viewer) == foxglove
    args: {scene: $(arg scene), avatars: $(arg avatars), out: $(arg out), record: false}
    forward: true
  # With Foxglove, one server shows every avatar (below), none per avatar.
  - file: scene.yaml
    ns: $(arg avatars)
    if: $(arg viewer) == foxglove
    args: {scene: $(arg scene), avatars: $(arg avatars), out: $(arg out), record: false, viewer: false}
    forward: true
nodes:
  - name: foxglove
    if: $(arg viewer) == foxglove
    module: ctroad.nodes.foxglove
    params: {avatars: $(arg avatars), port: $(arg port)}
  - name: recorder
    if: $(arg record)
    module: ctroad.nodes.recorder
    respawn: {delay_s: 0.2, max: 3}
    # /render/frame (each avatar's live JPEGs) is left out in every namespace, as scene.yaml does.
    params: {out_dir: $(arg out), folder: launch, file_name: run.mcap, exclude: [/rt/clock_ack, /render/frame]}
