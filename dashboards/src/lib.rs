//! # tellegen-dashboards
//!
//! Monitoring of a running set from this or another machine, over Zenoh, read-only:
//!
//! * [`codec`]: every message type as JSON with its JSON schema;
//! * [`recording`]: MCAP recordings (write, and read with damage located by byte offset);
//! * [`record`]: the recorder (`tellegen record`), [`replay`] (`tellegen replay`) and [`plots`]
//!   (`tellegen plot`), with [`figure`] drawing PNG and SVG;
//! * [`mirror`]: the monitoring topics as JSON under `tellegen-json/...` (`tellegen mirror`);
//! * [`view`]: the latest state of every robot from its messages, drawn by [`top`]
//!   (`tellegen top`).

pub mod codec;
pub mod error;
pub mod figure;
pub mod frame;
pub mod listen;
pub mod mirror;
pub mod plots;
pub mod record;
pub mod recording;
pub mod replay;
pub mod top;
pub mod view;
pub mod web;

pub use error::{Error, Result};
