# The paper's pass test on scene C: scene.yaml with scene:=C (every argument of scene.yaml works here).
include: [{file: scene.yaml, args: {scene: C}, forward: true}]
