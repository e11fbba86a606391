//! Prints the worst-case bus-load table of the CAN protocol at 1 kHz (docs/can-protocol.md):
//! `cargo run -p maglev-shared --example bus_load`.

use maglev_shared::can::busload::bus_load;
use maglev_shared::can::{BusMode, ProtocolConfig};

fn main() {
    println!(
        "| bus | K | frames/tick (sensor + command) | sensor µs | command µs | load | load with sim truth |"
    );
    println!("|---|---|---|---|---|---|---|");
    let buses = [
        ("classic 1 Mbit/s", BusMode::Classic, 1_000_000, 1_000_000),
        ("FD 1 / 2 Mbit/s", BusMode::Fd, 1_000_000, 2_000_000),
        ("FD 1 / 5 Mbit/s", BusMode::Fd, 1_000_000, 5_000_000),
    ];
    for (name, mode, nominal, data) in buses {
        for k in [2usize, 4, 8] {
            let (Some(real), Some(sim)) = (
                ProtocolConfig::new(mode, k, true, false),
                ProtocolConfig::new(mode, k, true, true),
            ) else {
                continue;
            };
            let a = bus_load(&real, nominal, data, 1e-3);
            let b = bus_load(&sim, nominal, data, 1e-3);
            println!(
                "| {name} | {k} | {} + {} | {:.1} | {:.1} | {:.1} % | {:.1} % |",
                a.sensor_frames,
                a.command_frames,
                a.sensor_time_s * 1e6,
                a.command_time_s * 1e6,
                a.load * 100.0,
                b.load * 100.0
            );
        }
    }
}
