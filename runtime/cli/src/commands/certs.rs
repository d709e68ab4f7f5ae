//! `tellegen certs`: a cell's certificates for TLS links and the access control (a certificate
//! authority and one certificate per identity; `tellegen_transport::pki`).

use std::path::PathBuf;

use anyhow::Result;
use tellegen_transport::pki;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Directory to write into (made if missing). A `ca.pem` and `ca.key` already there sign the
    /// new certificates; else a new authority is made there.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Host name or address the processes are reached at (repeatable); a connecting process
    /// checks a listener's certificate against it.
    #[arg(long = "host", value_name = "HOST", default_values = ["localhost", "127.0.0.1"])]
    hosts: Vec<String>,
    /// Days the certificates are valid.
    #[arg(long, default_value_t = 365)]
    days: u32,
    /// Identities to issue (default: every role: launcher bridge torque planner monitor mirror
    /// replay cli).
    identities: Vec<String>,
}

pub fn run(a: Args) -> Result<()> {
    let identities = if a.identities.is_empty() {
        pki::ROLES.map(str::to_owned).to_vec()
    } else {
        a.identities
    };
    let issued = pki::issue(&a.out, &identities, &a.hosts, a.days)?;
    let ca = a.out.join("ca.pem");
    if issued.new_authority {
        println!(
            "certs: new certificate authority {} (keep {} secret: it signs members)",
            ca.display(),
            a.out.join("ca.key").display()
        );
    } else {
        println!("certs: signed by the existing authority {}", ca.display());
    }
    for c in &issued.certificates {
        println!("certs: {}", c.display());
    }
    println!(
        "certs: valid {} days for {}; identities {}",
        a.days,
        a.hosts.join(", "),
        identities.join(", ")
    );
    Ok(())
}
