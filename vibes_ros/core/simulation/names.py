"""Names the simulator accepts (light module: the CLI builds its help from these)."""

#: Scene names accepted by scenes.build_scene.
SCENE_NAMES = ('logo', 'checkerboard', 'pattern', 'circle', 'stagger', 'side_by_side',
               'three_planes', 'tilted')
#: Scene motions: the paper's robot-arm moves, the faster variant, or none.
SCENE_MOTIONS = ('robot', 'robot_fast', 'static')
#: Recordings of one scene: static camera, vibrating camera, vibrating with true motion removed.
RECORDINGS = ('sev', 'vev', 'oracle')
