fn main() {
    let e = pa_sim::ur3::embodiment();
    let mut q = pa_sim::ur3::ready_joints(&e);
    let cam = e.camera("third-person").unwrap();
    for open in [0.0, 0.05, 0.1] {
        q[6] = open;
        let k = e.keypoints_world(&q);
        let a = cam.project(k[5]).unwrap().0; let b = cam.project(k[6]).unwrap().0;
        println!("open {open}: wrist3 {a:?} tip {b:?} diff {:?}", b - a);
    }
    let t = e.tcp(0, &q); println!("y6 {:?}", t.y_axis);
}
