# Every task kind, small: an explicit Facade, an automatic one with selection, a
# two-point sweep, rendered frames.
sequence: kinds
set: set.yaml
resolution: [16, 10]
spp: 2
frames: { render: true, chunk: 2 }
select_facades: true
facades:
  - { name: f1, at: [0, 1, 0], resolution: 8, tiles: 2, spp: 1, mesh: adaptive:0.05, discontinuity: keep }
shots:
  - name: sh010
    frames: [1, 3]
    camera: { position: [0, 1, 0], look_at: [0, 0.5, -2], fov: 50 }
    foreground:
      materials:
        clay: { diffuse: [0.7, 0.6, 0.5] }
      objects:
        - { shape: sphere, subdivisions: 1, material: clay, transform: { scale: 0.2, translate: [0.3, 0.4, -1.5] } }
    facade: f1
    mode: lighting
    validate: { frames: [first, last], resolution_scale: 0.5, spp: 2, max_spp: 4, error_budget: 0.5 }
  - name: sh020
    frames: [1, 2]
    camera:
      keys:
        - { frame: 1, position: [0, 1, 0.5], look_at: [0, 0.5, -2], fov: 40 }
        - { frame: 2, position: [0.01, 1, 0.5], look_at: [0, 0.5, -2], fov: 40 }
    facade: auto
    mode: visible
    validate: { frames: [middle], resolution_scale: 0.5, spp: 2, max_spp: 4, error_budget: 0.5 }
sweep:
  shots: [sh010]
  axes:
    mesh: [uniform:2, adaptive:0.05]
    render_spp: [4]
