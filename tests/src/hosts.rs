//! Hosts on one machine for multi-host tests: one network namespace per host, each joined by a
//! veth pair to a switch (a Linux bridge in a namespace of its own), with an address in
//! `10.77.0.0/24` that exists only inside these namespaces. A process started on a host also has
//! its own shared memory (private tmpfs on `/dev/shm` and iceoryx2's `/tmp/iceoryx2`), so
//! co-located processes of one host use iceoryx2 and processes of two hosts can only meet over
//! the network, as on separate machines. Everything is removed when the [`Hosts`] is dropped,
//! also when a test fails; namespaces left by a killed test run are removed by the next.

use std::process::{Command, Output};

use crate::{Binary, Running};

/// The switch's namespace and the hosts', by name.
#[derive(Debug)]
pub struct Hosts {
    prefix: String,
    names: Vec<String>,
    /// `ip -batch` in the switch's namespace, for [`Hosts::plug`]: a running
    /// `ip` takes a cable out within microseconds of being told, a new one needs milliseconds.
    switch_ip: std::sync::Mutex<Option<BatchIp>>,
}

#[derive(Debug)]
struct BatchIp {
    child: std::process::Child,
    stdin: std::process::ChildStdin,
    stdout: std::io::BufReader<std::process::ChildStdout>,
}

/// When a cable was pulled or plugged: between these two Unix times \[ns\].
#[derive(Debug, Clone, Copy)]
pub struct Plugged {
    /// Just before the link changed \[ns\].
    pub before_ns: u64,
    /// Just after \[ns\].
    pub after_ns: u64,
}

/// Runs `ip` with `args`; its stderr on failure.
fn ip(args: &[&str]) -> Result<(), String> {
    let out = Command::new("ip")
        .args(args)
        .output()
        .map_err(|e| format!("running `ip`: {e}"))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(format!(
            "`ip {}`: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr).trim()
        ))
    }
}

/// Namespaces of earlier runs whose test process is gone (named `tlg<pid>-...`).
fn remove_leftovers() {
    let Ok(out) = Command::new("ip").args(["netns", "list"]).output() else {
        return;
    };
    for line in String::from_utf8_lossy(&out.stdout).lines() {
        let name = line.split_whitespace().next().unwrap_or_default();
        let Some(pid) = name
            .strip_prefix("tlg")
            .and_then(|r| r.split('-').next())
            .and_then(|p| p.parse::<i32>().ok())
        else {
            continue;
        };
        let alive = nix::sys::signal::kill(nix::unistd::Pid::from_raw(pid), None).is_ok();
        if !alive {
            let _ = ip(&["netns", "del", name]);
        }
    }
}

impl Hosts {
    /// The hosts `names` (`10.77.0.1`, `.2`, ... in this order) on one switch; `Err` with the
    /// reason where namespaces cannot be made (not root, no iproute2, no kernel support): the
    /// caller skips. `tag` tells apart the host sets of tests running at once.
    pub fn create(tag: &str, names: &[&str]) -> Result<Hosts, String> {
        remove_leftovers();
        let prefix = format!("tlg{}-{tag}", std::process::id());
        let mut hosts = Hosts {
            prefix,
            names: Vec::new(),
            switch_ip: std::sync::Mutex::new(None),
        };
        let sw = hosts.switch();
        ip(&["netns", "add", &sw])?;
        hosts.names.push(sw.clone()); // removed on drop from here on
        ip(&["-n", &sw, "link", "add", "br0", "type", "bridge"])?;
        ip(&["-n", &sw, "link", "set", "br0", "up"])?;
        for (i, name) in names.iter().enumerate() {
            let ns = hosts.ns(name);
            ip(&["netns", "add", &ns])?;
            hosts.names.push(ns.clone());
            let port = format!("p{i}");
            ip(&["-n", &ns, "link", "set", "lo", "up"])?;
            ip(&[
                "-n", &ns, "link", "add", "eth0", "type", "veth", "peer", "name", &port, "netns",
                &sw,
            ])?;
            ip(&["-n", &sw, "link", "set", &port, "master", "br0", "up"])?;
            let addr = format!("{}/24", address(i));
            ip(&["-n", &ns, "addr", "add", &addr, "dev", "eth0"])?;
            ip(&["-n", &ns, "link", "set", "eth0", "up"])?;
        }
        hosts.start_switch_ip()?;
        Ok(hosts)
    }

    /// `ip -batch` on the switch, line-buffered so that each command's answer comes at once.
    fn start_switch_ip(&self) -> Result<(), String> {
        let mut child = Command::new("stdbuf")
            .args(["-oL", "ip", "-n", &self.switch(), "-batch", "-"])
            .stdin(std::process::Stdio::piped())
            .stdout(std::process::Stdio::piped())
            .spawn()
            .map_err(|e| format!("starting `stdbuf -oL ip -batch -`: {e}"))?;
        let ip = BatchIp {
            stdin: child.stdin.take().expect("piped stdin"),
            stdout: std::io::BufReader::new(child.stdout.take().expect("piped stdout")),
            child,
        };
        *self.switch_ip.lock().unwrap_or_else(|p| p.into_inner()) = Some(ip);
        Ok(())
    }

    fn switch(&self) -> String {
        format!("{}-sw", self.prefix)
    }

    fn ns(&self, host: &str) -> String {
        format!("{}-{host}", self.prefix)
    }

    fn index(&self, host: &str) -> usize {
        let ns = self.ns(host);
        // names[0] is the switch
        self.names
            .iter()
            .skip(1)
            .position(|n| *n == ns)
            .unwrap_or_else(|| panic!("no host `{host}`"))
    }

    /// The host's address.
    pub fn addr(&self, host: &str) -> String {
        address(self.index(host))
    }

    /// Unplug (`false`) or plug back (`true`) the host's cable: its port on the switch goes down
    /// or up, somewhere in the returned window.
    pub fn plug(&self, host: &str, up: bool) -> Plugged {
        use std::io::{BufRead, Write};
        let port = format!("p{}", self.index(host));
        let mut guard = self.switch_ip.lock().unwrap_or_else(|p| p.into_inner());
        let ip = guard.as_mut().expect("started by `create`");
        let state = if up { "up" } else { "down" };
        let before_ns = crate::unix_ns();
        // the change, then a question whose answer says the change is made
        writeln!(ip.stdin, "link set {port} {state}\nlink show dev {port}")
            .and_then(|()| ip.stdin.flush())
            .unwrap_or_else(|e| panic!("writing to `ip -batch`: {e}"));
        let mut line = String::new();
        while !line.contains(&format!(": {port}@")) {
            line.clear();
            let n = ip
                .stdout
                .read_line(&mut line)
                .unwrap_or_else(|e| panic!("reading from `ip -batch`: {e}"));
            assert!(n > 0, "`ip -batch` ended");
        }
        Plugged {
            before_ns,
            after_ns: crate::unix_ns(),
        }
    }

    /// A relay on `host`'s address from UDP port `listen` to its port `target`, adding
    /// `impairment` in both directions: a link to the target dialled at `listen` is impaired
    /// (see [`crate::impair`]).
    pub fn impaired_link(
        &self,
        host: &str,
        listen: u16,
        target: u16,
        impairment: crate::impair::Impairment,
    ) -> crate::impair::Impaired {
        let at = |port: u16| std::net::SocketAddr::from((self.ip(host), port));
        crate::impair::Impaired::start(&self.ns(host), at(listen), at(target), impairment)
            .unwrap_or_else(|e| panic!("an impaired link on {host}: {e}"))
    }

    fn ip(&self, host: &str) -> std::net::Ipv4Addr {
        self.addr(host).parse().expect("an IPv4 address")
    }

    /// `cmd` on `host`, in the host's network namespace, with its own shared memory and its own
    /// runtime directories (each host's launcher keeps its stop and its processes' claims).
    fn command(&self, host: &str, exe: &str) -> Command {
        let mut c = Command::new("ip");
        c.args(["netns", "exec", &self.ns(host)]);
        c.args(["unshare", "--mount", "--propagation", "private", "sh", "-c"]);
        c.arg(
            "mount -t tmpfs tellegen-shm /dev/shm && mkdir -p /tmp/iceoryx2 \
             && mount -t tmpfs tellegen-iceoryx2 /tmp/iceoryx2 \
             && mkdir -p /tmp/tellegen-host && mount -t tmpfs -o mode=0700 tellegen-run \
             /tmp/tellegen-host && export TELLEGEN_RUNTIME_DIR=/tmp/tellegen-host \
             && exec \"$0\" \"$@\"",
        );
        c.arg(exe);
        c
    }

    /// Start `bin` with `args` on `host` (the process id is the binary's: `ip`, `unshare` and
    /// the shell exec it).
    pub fn spawn(&self, host: &str, bin: &Binary, args: &[&str]) -> Running {
        let mut c = self.command(host, bin.path());
        c.args(args);
        Running::start(c, &format!("[{host}] {}", args.join(" ")))
    }

    /// Run `bin` with `args` on `host` to its end.
    pub fn run(&self, host: &str, bin: &Binary, args: &[&str]) -> Output {
        let mut c = self.command(host, bin.path());
        c.args(args).current_dir(crate::root());
        c.output()
            .unwrap_or_else(|e| panic!("running on {host}: {e}"))
    }
}

fn address(i: usize) -> String {
    format!("10.77.0.{}", i + 1)
}

impl Drop for Hosts {
    fn drop(&mut self) {
        if let Some(mut ip) = self
            .switch_ip
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .take()
        {
            let _ = ip.child.kill();
            let _ = ip.child.wait();
        }
        // the hosts' processes are the tests' `Running`s, killed when they drop; a namespace's
        // veth ends go with it
        for n in self.names.iter().rev() {
            if let Err(e) = ip(&["netns", "del", n]) {
                eprintln!("removing namespace {n}: {e}");
            }
        }
    }
}
