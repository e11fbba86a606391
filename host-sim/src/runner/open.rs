//! Opening the link a run names: in process, iceoryx2 (spawning `maglev-ctl` unless the
//! controller is external), CAN loopback or SocketCAN.

use std::time::Duration;

use maglev_scenario::ValidScenario;

use super::{LinkSpec, Mode, RunOptions};
use crate::ctl::process::{CtlArgs, CtlLink, CtlSpawn};
use crate::link::iceoryx::{self, IceoryxOptions, WakeUp};
use crate::link::{ControllerLink, LinkError, inproc};

/// Open the link a [`RunOptions`] names (not used in paper loop form).
pub fn open_link(
    scenario: &ValidScenario,
    opts: &RunOptions,
) -> Result<Box<dyn ControllerLink>, LinkError> {
    match &opts.link {
        LinkSpec::Inproc => Ok(inproc::open(scenario)),
        LinkSpec::Iceoryx2 => {
            let mut io = IceoryxOptions::new(opts.service.clone());
            io.peer_timeout = opts.peer_timeout;
            io.wakeup = opts.wakeup.unwrap_or(match opts.mode {
                Mode::Lockstep => WakeUp::BusyPoll,
                Mode::Realtime => WakeUp::Event,
            });
            if opts.mode == Mode::Realtime {
                io.wait_nap = Some(Duration::from_micros(10));
            }
            io.config = Some(crate::amplifier::config_set(scenario).map_err(|error| {
                LinkError::Protocol {
                    link: opts.link.to_string(),
                    error,
                }
            })?);
            if !opts.external_controller {
                // Realtime: let the controller sleep between ticks (see ctl::iceoryx).
                let path = opts.scenario_path.clone().unwrap_or_default();
                let mut args = CtlArgs::new(CtlLink::Iceoryx2, path);
                args.cpu = opts.pin_cpus.map(|(_, cpu)| cpu);
                if opts.mode == Mode::Realtime {
                    (args.spin_us, args.nap_us) = (30, 20);
                    args.rt_priority = opts.realtime.fifo_priority;
                }
                io.spawn = Some(CtlSpawn {
                    exe: opts.controller_exe.clone(),
                    scenario: scenario.clone(),
                    args,
                });
            }
            Ok(iceoryx::open(&io)?)
        }
        LinkSpec::CanLoopback => Ok(crate::link::can_loopback::open(
            scenario,
            opts.can_log.as_deref(),
        )?),
        LinkSpec::Can(iface) => {
            // The controller process gets the effective scenario (file + --set) from the link.
            let path = opts.scenario_path.clone().unwrap_or_default();
            Ok(crate::link::socketcan::open(
                iface,
                &path,
                scenario,
                opts.can_log.as_deref(),
                !opts.external_controller,
            )?)
        }
    }
}
