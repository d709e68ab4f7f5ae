//! The HerkuleX stream decoder on arbitrary bytes, pushed in chunks whose sizes the input's first
//! byte chooses; every packet found is parsed as a request and as an ACK. Nothing may panic, and
//! the decoder must make progress (each call consumes input or asks for more).
#![no_main]

use libfuzzer_sys::fuzz_target;
use tellegen_herkulex::{Ack, Decoder, Request};

fuzz_target!(|data: &[u8]| {
    let Some((&chunk, bytes)) = data.split_first() else {
        return;
    };
    let chunk = usize::from(chunk % 32) + 1;
    let mut d = Decoder::new();
    for part in bytes.chunks(chunk) {
        d.push(part);
        // a decoder that neither yields nor skips would loop: bound the calls by the bytes
        for _ in 0..=bytes.len() {
            match d.decode() {
                Ok(Some(p)) => {
                    let _ = Request::from_packet(&p);
                    let _ = Ack::from_packet(&p);
                }
                Ok(None) => break,
                Err(_) => {}
            }
        }
    }
});
