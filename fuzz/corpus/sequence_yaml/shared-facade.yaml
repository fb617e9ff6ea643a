# Several shots lit by one explicit Facade: it is baked once and its cost is shared.
sequence: shared
set: cornell.yaml
quality: preview              # a preset of config/default.yaml; --quality overrides
output: facade-out/shared     # default ./facade-out
cache: .facade-cache          # default .facade-cache beside this file; shareable

facades:
  - name: centre
    at: [0, 0, 0]             # capture point
    resolution: 128           # per face side; unset keys come from the preset
    tiles: 2
    spp: 64
    mesh: adaptive:0.01       # or uniform:G
    discontinuity: cut        # or keep

shots:
  - name: sh010
    frames: [1, 48]
    camera: { position: [0, 0, 0.9], look_at: [0, 0, 0], fov: 40 }
    foreground:
      materials: { clay: { diffuse: [0.7, 0.6, 0.5] } }
      objects: [{ shape: sphere, subdivisions: 4, material: clay, transform: { scale: 0.2 } }]
    facade: centre
    mode: lighting            # the Facade lights the foreground; `visible` replaces the set
    validate:
      frames: [first, middle, last]   # or frame numbers
      resolution_scale: 0.5
      spp: 32
      error_budget: 0.02

  - name: sh020
    frames: [1, 96]
    camera: { position: [0.3, 0.1, 0.9], look_at: [0, 0, 0], fov: 35 }
    foreground:
      materials: { paint: { diffuse: [0.2, 0.4, 0.7] } }
      objects: [{ shape: cube, material: paint, transform: { scale: 0.15, rotate: { axis: [0, 1, 0], degrees: 20 } } }]
    facade: centre
    mode: lighting

  - name: sh030
    frames: [1, 12]
    camera: { position: [0, 0.5, 0.5], look_at: [0, -1, -0.5], fov: 50 }
    facade: none              # rendered with the full set only: no Facade, no savings
