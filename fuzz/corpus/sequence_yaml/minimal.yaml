# The smallest useful sequence: one set, one shot, everything else from the quality
# preset (config/default.yaml). Run it with `facade run jobs/examples/minimal.yaml`.
sequence: minimal
set: cornell.yaml             # a scene file, relative to this file
shots:
  - name: sh010
    frames: [1, 24]
    camera: { position: [0, 0, 0.6], look_at: [0, -0.2, -1], fov: 45 }
    foreground:
      materials:
        clay: { diffuse: [0.7, 0.6, 0.5] }
      objects:
        - { shape: sphere, subdivisions: 4, material: clay, transform: { scale: 0.15, translate: [0, -0.3, 0] } }
    # facade: auto (the default) plans a Facade at the centre of the camera path
