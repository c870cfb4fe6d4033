# The paper's pass test on scene D: scene.yaml with scene:=D (every argument of scene.yaml works here).
include: [{file: scene.yaml, args: {scene: D}, forward: true}]
