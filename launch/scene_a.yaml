# The paper's pass test on scene A: scene.yaml with scene:=A (every argument of scene.yaml works here).
include: [{file: scene.yaml, args: {scene: A}, forward: true}]
