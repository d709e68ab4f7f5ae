//! `tellegen router`: a Zenoh router for a set spread over hosts (`tellegen_transport::router`).
//! The set file gives the links' security (TLS, access control) and, unless `--listen` is given,
//! where to listen; its `connect` is the peers' way to the router and is not used here. A router
//! joins other routers with `--connect`.

use anyhow::Result;
use tellegen_launch::SetConfig;

use super::connection::serve;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Set file (TOML): its \[zenoh\] tls, access_control and listen. Default: the embedded
    /// simulated set.
    #[arg(long, value_name = "FILE")]
    pub(crate) config: Option<std::path::PathBuf>,
    /// Endpoint to listen on (repeatable), e.g. tcp/192.168.1.20:7447; replaces the set file's.
    #[arg(long, value_name = "ENDPOINT")]
    listen: Vec<String>,
    /// Another router to join (repeatable).
    #[arg(long, value_name = "ENDPOINT")]
    connect: Vec<String>,
    /// The identity presented on TLS links, the certificate `<tls.dir>/NAME.pem` (default: router).
    #[arg(long, value_name = "NAME")]
    identity: Option<String>,
}

pub fn run(a: Args, set: SetConfig) -> Result<()> {
    let mut zenoh = set.transport.zenoh;
    if !a.listen.is_empty() {
        zenoh.listen = a.listen;
    }
    zenoh.connect = a.connect;
    zenoh.identity = a.identity;
    let listen = zenoh.listen.clone();
    serve(|stop| async move {
        let ready = |zid: &str| {
            // on stdout at once: scripts and tests wait for this line
            println!("router: listening on {} (zid {zid})", listen.join(", "));
        };
        tellegen_transport::router::run(&zenoh, ready, stop).await?;
        println!("router: stopped");
        Ok(())
    })
}
