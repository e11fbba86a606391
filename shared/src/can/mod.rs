//! The CAN / CAN FD wire protocol between the onboard controller and the magnet amplifiers plus
//! the accelerometer node. (Filled in by the protocol work, issue 2.)
