# A tiny set: a floor, a box and a light.
materials:
  grey: { diffuse: [0.6, 0.6, 0.6] }
objects:
  - { name: floor, shape: rectangle, material: grey, transform: { scale: 4, rotate: { axis: [1, 0, 0], degrees: -90 } } }
  - { name: box, shape: cube, material: grey, transform: { scale: 0.5, translate: [0, 0.5, -2] } }
  - { name: lamp, shape: rectangle, emission: [5, 5, 5], transform: { scale: 0.5, rotate: { axis: [1, 0, 0], degrees: 90 }, translate: [0, 3, -2] } }
environment: { constant: [0.1, 0.1, 0.2] }
