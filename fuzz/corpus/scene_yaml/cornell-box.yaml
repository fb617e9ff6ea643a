# Mitsuba 3's built-in Cornell box (mitsuba.cornell_box()), parameter for parameter, as
# written out in ../shared/reference/cornell-box/README.md. The walls and the light use
# Mitsuba's own matrices; the boxes use scale/rotate/translate (which reproduce them).
materials:
  white: { diffuse: [0.885809, 0.698859, 0.666422] }
  red:   { diffuse: [0.570068, 0.0430135, 0.0443706] }
  green: { diffuse: [0.105421, 0.37798, 0.076425] }

objects:
  - name: floor
    shape: rectangle
    material: white
    transform: { matrix: [[1, 0, 0, 0], [0, 0, 1, -1], [0, -1, 0, 0]] }
  - name: ceiling
    shape: rectangle
    material: white
    transform: { matrix: [[1, 0, 0, 0], [0, 0, -1, 1], [0, 1, 0, 0]] }
  - name: back
    shape: rectangle
    material: white
    transform: { matrix: [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, -1]] }
  - name: green-wall
    shape: rectangle
    material: green
    transform: { matrix: [[0, 0, -1, 1], [0, 1, 0, 0], [1, 0, 0, 0]] }
  - name: red-wall
    shape: rectangle
    material: red
    transform: { matrix: [[0, 0, 1, -1], [0, 1, 0, 0], [-1, 0, 0, 0]] }
  - name: small-box
    shape: cube
    material: white
    transform:
      scale: 0.3
      rotate: { axis: [0, 1, 0], degrees: -17.0 }
      translate: [0.335, -0.7, 0.38]
  - name: large-box
    shape: cube
    material: white
    transform:
      scale: [0.3, 0.61, 0.3]
      rotate: { axis: [0, 1, 0], degrees: 18.25 }
      translate: [-0.33, -0.4, -0.28]
  - name: light
    shape: rectangle
    material: white
    emission: [18.387, 13.9873, 6.75357]
    transform: { matrix: [[0.23, 0, 0, 0], [0, 0, -0.19, 0.99], [0, 0.19, 0, 0.01]] }

cameras:
  main:
    position: [0, 0, 3.9]
    look_at: [0, 0, 0]
    up: [0, 1, 0]
    fov: 39.3077
    fov_axis: x
    resolution: [256, 256]
    near: 0.001
    far: 100
