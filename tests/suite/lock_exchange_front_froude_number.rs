//! Contract: the lock-exchange front over a no-slip floor travels at a Froude number
//! Fr = U_f / sqrt(g' H) in the published range. Energy-conserving theory gives 0.5 (Benjamin 1968);
//! over a no-slip floor experiments and simulations give about 0.40–0.48 (Keller & Chyou 1991;
//! Härtel, Meiburg & Necker 2000; Shin, Dalziel & Linden 2004), lower at lower Reynolds number.

use dumpsim::fluid::setups::{lock_exchange, lock_front_speed, run_lock_exchange};

#[test]
fn front_froude_number_falls_in_the_published_no_slip_range() {
    let (drho, h, l) = (0.01, 0.1, 1.0);
    let mut f = lock_exchange(drho, h, l, 320, 32).unwrap();
    let front = run_lock_exchange(&mut f, drho, 12.0).unwrap();
    let speed = lock_front_speed(&front, h, l)
        .expect("the front travelled across the constant-speed phase");
    let fr = speed / (9.81 * drho * h).sqrt();
    println!("lock exchange: front speed {speed:.4} m/s, Fr = {fr:.3}");
    assert!((0.40..=0.48).contains(&fr), "Fr = {fr:.3}");
}
