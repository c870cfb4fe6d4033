# The paper's pass test on scene B: scene.yaml with scene:=B (every argument of scene.yaml works here).
include: [{file: scene.yaml, args: {scene: B}, forward: true}]
