sequence: tiny
set: set.yaml
resolution: [32, 18]
spp: 4
select_facades: false
facades:
  - { name: f1, at: [0, 1, 0], resolution: 8, tiles: 1, spp: 1, mesh: uniform:2, discontinuity: cut }
shots:
  - name: sh010
    frames: [1, 2]
    camera: { position: [0, 1, 0], look_at: [0, 0.5, -2], fov: 50 }
    facade: f1
    mode: visible
    validate: { frames: [first], resolution_scale: 0.5, spp: 2, max_spp: 4, error_budget: 0.5 }
