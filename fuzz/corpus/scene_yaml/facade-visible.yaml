# A foreground in front of a baked Facade (the fixture's facade/).
materials:
  coat: { diffuse: [0.6, 0.15, 0.12] }
objects:
  - { name: hero, shape: cube, material: coat, transform: { scale: [0.3, 0.5, 0.3], rotate: { axis: [0, 1, 0], degrees: 30 }, translate: [0.5, 0.5, -1] } }
cameras:
  cam: { position: [0, 1, 0], look_at: [0, 1, -1], fov: 60, resolution: [16, 9] }
facade: { asset: facade, mode: visible }
sun: { direction: [0, 1, 0], radiance: [10, 10, 10] }
