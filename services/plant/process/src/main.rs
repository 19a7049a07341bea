//! `octo-plant`: the vehicle as a process — publishes the state of every frame, applies the
//! motor command of that frame, records the flight. Lockstep: waits for each command. Real
//! time: ticks on absolute 1 ms deadlines and holds the last good command when one is late.
//! Started by the supervisor with `--run <run folder>`.

mod process;

use octo_runtime::service::main_of;
use shared_types::messages::Stage;

fn main() {
    std::process::exit(main_of(Stage::Plant, process::run));
}
