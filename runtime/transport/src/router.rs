//! A Zenoh router for a cell spread over several hosts (`tellegen router`): the processes of
//! each host connect to it by configuration alone (`[zenoh] connect` in the set file) and it
//! forwards between hosts. It is the set's Zenoh configuration in router mode, so a secured set's
//! router presents its own certificate (identity `router`) and enforces the set's access control
//! on every link: behind a router, the processes it serves see its identity, not the sender's,
//! and what a monitor may not publish is refused here, at the monitor's link.

use std::future::Future;

use crate::{Error, Mode, Result, ZenohConfig};

/// The identity a router presents on TLS links unless told otherwise.
pub const IDENTITY: &str = "router";

/// Serve as a router on `config.listen` until `shutdown`. `ready` is called once the router
/// listens, with its Zenoh id (the command prints it; tests wait for it).
pub async fn run(
    config: &ZenohConfig,
    ready: impl FnOnce(&str),
    shutdown: impl Future<Output = ()>,
) -> Result<()> {
    if config.listen.is_empty() {
        return Err(Error::RouterDeaf);
    }
    let mut config = config.clone();
    config.mode = Mode::Router;
    config.identity.get_or_insert_with(|| IDENTITY.to_owned());
    // zenoh binds its listeners before `open` returns: past it, peers can connect
    let session = zenoh::open(config.to_zenoh()?)
        .await
        .map_err(Error::Zenoh)?;
    ready(&session.zid().to_string());
    shutdown.await;
    session.close().await.map_err(Error::Zenoh)
}
