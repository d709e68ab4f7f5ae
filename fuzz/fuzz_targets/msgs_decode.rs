//! The message decoder on arbitrary bytes, as every payload type; what decodes must encode to
//! bytes that decode to the same message.
#![no_main]

use libfuzzer_sys::fuzz_target;
use tellegen_msgs::{
    ActuatorState, EStop, Heartbeat, JointReactions, JointState, Message, ServoStatus, Setpoint, TaskRequest,
    TaskStatus, TorqueCommand, decode, encode,
};

fn round_trip<T: Message + PartialEq + std::fmt::Debug>(bytes: &[u8]) {
    if let Ok(m) = decode::<T>(bytes) {
        let again: T = decode(&encode(&m)).expect("a decoded message re-encodes");
        // NaN payloads compare unequal: compare the bytes instead
        assert_eq!(encode(&again), encode(&m));
    }
}

fuzz_target!(|data: &[u8]| {
    round_trip::<JointState>(data);
    round_trip::<Setpoint>(data);
    round_trip::<TorqueCommand>(data);
    round_trip::<JointReactions>(data);
    round_trip::<ServoStatus>(data);
    round_trip::<TaskRequest>(data);
    round_trip::<TaskStatus>(data);
    round_trip::<Heartbeat>(data);
    round_trip::<ActuatorState>(data);
    round_trip::<EStop>(data);
});
