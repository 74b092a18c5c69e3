fn main() {
    let n: usize = std::env::args().nth(1).map(|s| s.parse().unwrap()).unwrap_or(2000);
    let e = pa_sim::ur3::embodiment();
    let ready = pa_sim::ur3::ready_joints(&e);
    let out = std::path::Path::new("/tmp/collect");
    let t = std::time::Instant::now();
    pa_adapter::collect(&e, &ready, &pa_adapter::CollectOptions { samples: n, save_frames: true, ..Default::default() }, out, &indicatif::ProgressBar::hidden()).unwrap();
    println!("collect {:?}", t.elapsed());
    let (_m, metrics) = pa_adapter::train(&e, "third-person", out, Default::default()).unwrap();
    println!("{}", metrics.table());
}
