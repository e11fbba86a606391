//! `maglev-ctl`: the firmware's `Controller` as a Linux process, on iceoryx2 or SocketCAN.
fn main() {
    eprintln!("maglev-ctl: not yet implemented (issue 5)");
    std::process::exit(2);
}
