# The embedded demo (`facade run` with no sequence): three shots on a night street, each
# a character lit by the street (`mode: lighting`: the Facade lights the foreground, the
# set itself is not rendered). sh010 and sh020 are filmed from the same spot, so they
# share one automatic Facade; sh030 is filmed elsewhere and gets its own.
sequence: night-street
set: street.yaml
quality: preview

shots:
  - name: sh010
    frames: [1, 48]
    camera: { position: [0, 1.7, 0], look_at: [0, 1.6, -10], fov: 50 }
    foreground:
      materials:
        coat: { diffuse: [0.6, 0.15, 0.12] }
      objects:
        - { name: hero, shape: sphere, subdivisions: 4, material: coat, transform: { scale: [0.35, 0.8, 0.35], translate: [0.3, 0.8, -3] } }
    facade: auto
    mode: lighting

  - name: sh020
    frames: [1, 72]
    camera: { position: [0, 1.7, 0], look_at: [3, 1.5, -6], fov: 40 }
    foreground:
      materials:
        coat: { diffuse: [0.15, 0.3, 0.6] }
      objects:
        - { name: sidekick, shape: cube, material: coat, transform: { scale: [0.3, 0.5, 0.3], rotate: { axis: [0, 1, 0], degrees: 30 }, translate: [1.2, 0.5, -3.5] } }
    facade: auto
    mode: lighting

  - name: sh030
    frames: [1, 24]
    camera:
      keys:
        - { frame: 1, position: [1, 1.6, 15], look_at: [1, 1.5, 5], fov: 45 }
        - { frame: 24, position: [1, 1.6, 14.996], look_at: [1, 1.5, 5], fov: 45 }
    foreground:
      materials:
        coat: { diffuse: [0.7, 0.7, 0.2] }
      objects:
        - { shape: sphere, subdivisions: 4, material: coat, transform: { scale: 0.4, translate: [1.5, 0.4, 11] } }
    facade: auto
    mode: lighting

# What cheaper or better Facades would cost and give for sh010: every combination of the
# axes is a Facade built (tasks shared where settings agree) and validated against the
# same converged references; the report draws each shot's Pareto front.
sweep:
  shots: [sh010]
  axes:
    resolution: [64, 128]
    mesh: [uniform:4, uniform:16, adaptive:0.05, adaptive:0.01]
    discontinuity: [keep, cut]
    render_spp: [16, 64, 256]
