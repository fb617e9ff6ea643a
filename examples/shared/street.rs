//! The demo street (`jobs/demo/street.yaml`, what `facade run` renders: 1.3M triangles,
//! most in emissive lamp spheres) with shot sh010's camera, as one scene, for the
//! benchmarks (`bench_render`) and the Mitsuba export (`export_mitsuba`).

/// The set file has no camera of its own: sh010's (jobs/demo/sequence.yaml) is added.
pub fn street_yaml(width: u32, height: u32) -> String {
    format!(
        "{}cameras:\n  sh010: {{ position: [0, 1.7, 0], look_at: [0, 1.6, -10], fov: 50, resolution: [{width}, {height}] }}\n",
        include_str!("../../jobs/demo/street.yaml")
    )
}
