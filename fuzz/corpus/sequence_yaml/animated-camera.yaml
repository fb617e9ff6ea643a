# A keyframed camera: position, look_at and fov are interpolated linearly per frame and
# held before the first and after the last key.
sequence: dolly
set: cornell.yaml
shots:
  - name: sh100
    frames: [1, 120]
    camera:
      up: [0, 1, 0]
      keys:
        - { frame: 1, position: [0, 0, 0.9], look_at: [0, -0.2, 0], fov: 40 }
        - { frame: 60, position: [0.2, 0, 0.85], look_at: [0, -0.2, 0], fov: 38 }
        - { frame: 120, position: [0.3, 0.1, 0.8], look_at: [0, -0.2, 0], fov: 35 }
    foreground:
      materials: { clay: { diffuse: [0.7, 0.6, 0.5] } }
      objects: [{ shape: sphere, subdivisions: 4, material: clay, transform: { scale: 0.15, translate: [0, -0.3, 0] } }]
    facade: auto
    validate: { frames: [first, middle, last] }
