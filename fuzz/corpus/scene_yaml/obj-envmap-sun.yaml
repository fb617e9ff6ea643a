materials:
  clay: { diffuse: [0.7, 0.6, 0.5], two_sided: true }
  dark: { diffuse: [0.05, 0.05, 0.05] }
objects:
  - { name: mesh, shape: obj, file: mesh.obj, material: clay, transform: { matrix: [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, -2]] } }
  - { shape: sphere, subdivisions: 1, material: dark, flip_normals: true, transform: { scale: [1, 2, 3], rotate: [{ axis: [0, 1, 0], degrees: 30 }, { axis: [1, 0, 0], degrees: 10 }], translate: [0, 1, 0] } }
  - { shape: rectangle, emission: [4, 4, 3], transform: { matrix: [[-1, 0, 0, 0], [0, 1, 0, 2], [0, 0, -1, 0], [0, 0, 0, 1]] } }
cameras:
  main: { to_world: [[-1, 0, 0, 0], [0, 1, 0, 1], [0, 0, -1, 4], [0, 0, 0, 1]], fov: 40, fov_axis: smaller, resolution: [64, 32], near: 0.1, far: 100 }
  side: { position: [3, 1, 0], look_at: [0, 0, 0], up: [0, 1, 0], fov: 30, fov_axis: y, resolution: [8, 8] }
environment: { map: env.exr, scale: 2, transform: { rotate: { axis: [0, 1, 0], degrees: 90 } } }
sun: { direction: [1, 2, 3], irradiance: [3, 3, 3], angular_diameter: 1 }
