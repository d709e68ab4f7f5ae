//! `tellegen top`: the monitor in a terminal (ratatui), one block per robot: the processes with
//! their loop rate, overruns and work p99 (lost ones marked), the task, and per joint the
//! measured and planned position, the tracking error, the velocity, the commanded torque, the
//! reaction force and the servo's status. Works over SSH; `--once` prints one frame as text
//! (no terminal needed).

use std::future::Future;
use std::time::{Duration, Instant};

use ratatui::Terminal;
use ratatui::backend::TestBackend;
use ratatui::layout::{Constraint, Layout};
use ratatui::style::{Color, Modifier, Style};
use ratatui::widgets::{Block, Borders, Paragraph, Row, Table};
use tellegen_transport::ZenohConfig;

use crate::error::{Error, Result};
use crate::listen::Feed;
use crate::view::{Robot, View};

/// What `tellegen top` watches.
#[derive(Debug, Clone)]
pub struct TopConfig {
    /// The session on the set (read-only: the `monitor` identity of a secured set).
    pub zenoh: ZenohConfig,
    /// Key expressions to watch (a monitor's: no command keys).
    pub keys: Vec<String>,
    /// Liveliness keys of the processes to show.
    pub tokens: String,
    /// How often the screen is drawn.
    pub refresh: Duration,
}

fn f(x: Option<&f64>) -> String {
    x.map_or("-".into(), |v| format!("{v:+.4}"))
}

fn robot_rows(r: &Robot) -> Vec<Row<'static>> {
    let n = r
        .joints
        .as_ref()
        .map_or(0, |j| j.q.len())
        .max(r.setpoint.as_ref().map_or(0, |s| s.q.len()));
    (0..n)
        .map(|i| {
            let q = r.joints.as_ref().and_then(|j| j.q.get(i));
            let qs = r.setpoint.as_ref().and_then(|s| s.q.get(i));
            let e = q.zip(qs).map(|(a, b)| b - a);
            let qd = r.joints.as_ref().and_then(|j| j.qd.get(i));
            let tau = r.command.as_ref().and_then(|c| c.tau.get(i));
            let force = r
                .reactions
                .as_ref()
                .and_then(|x| x.wrenches.get(i))
                .map(|w| (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt());
            // servo ids follow the joints (1-based) in the shipped sets
            let servo = r.servos.values().nth(i);
            let servo_text = servo.map_or("-".into(), |s| {
                format!(
                    "id {} {} V {:.1} T {} err {:02x}/{:02x} crc {} to {}",
                    s.servo_id,
                    if s.torque_on { "on" } else { "off" },
                    s.voltage_v,
                    s.temperature_raw,
                    s.status_error,
                    s.status_detail,
                    s.checksum_errors,
                    s.timeouts
                )
            });
            let style = match servo {
                Some(s) if s.status_error != 0 => Style::default().fg(Color::Red),
                _ => Style::default(),
            };
            Row::new(vec![
                format!("{}", i + 1),
                f(q),
                f(qs),
                f(e.as_ref()),
                f(qd),
                f(tau),
                f(force.as_ref()),
                servo_text,
            ])
            .style(style)
        })
        .collect()
}

/// Draws the view.
pub fn draw(frame: &mut ratatui::Frame, view: &View, now: Instant) {
    let area = frame.area();
    if view.robots.is_empty() {
        frame.render_widget(
            Paragraph::new("waiting for a set (no messages yet)")
                .block(Block::default().borders(Borders::ALL).title("tellegen top")),
            area,
        );
        return;
    }
    let blocks = Layout::vertical(vec![Constraint::Fill(1); view.robots.len()]).split(area);
    for ((id, r), area) in view.robots.iter().zip(blocks.iter()) {
        let age = r
            .last
            .map_or(f64::INFINITY, |t| now.duration_since(t).as_secs_f64());
        let connected = age < 1.0;
        let task = r.task.as_ref().map_or("no task".into(), |t| {
            format!("task {}: {:?}", t.id, t.state)
        });
        let actuators = match &r.actuators {
            None => String::new(),
            Some(a) => match &a.safe {
                None => "  actuators following commands".into(),
                Some(why) => format!("  actuators SAFE: {why}"),
            },
        };
        let title = format!(
            " {id}  {}  {} messages  {task}{actuators} ",
            if connected {
                "live".to_string()
            } else {
                format!("DISCONNECTED (silent {age:.1} s)")
            },
            r.messages
        );
        let block = Block::default()
            .borders(Borders::ALL)
            .title(title)
            .border_style(if connected {
                Style::default()
            } else {
                Style::default().fg(Color::Red)
            });
        let inner = block.inner(*area);
        frame.render_widget(block, *area);
        let parts = Layout::vertical([
            Constraint::Length(r.processes.len() as u16 + 1),
            Constraint::Fill(1),
        ])
        .split(inner);
        let procs: Vec<Row> = r
            .processes
            .iter()
            .map(|(name, p)| {
                let lost = p.lost(now);
                let beat = |f: &dyn Fn(&tellegen_msgs::Heartbeat) -> String| {
                    p.heartbeat.as_ref().map_or("-".into(), f)
                };
                Row::new(vec![
                    name.clone(),
                    if lost { "LOST".into() } else { "alive".into() },
                    beat(&|h| format!("{:.0} Hz", h.rate_hz)),
                    beat(&|h| format!("{} overruns", h.overruns)),
                    beat(&|h| format!("p99 {:.0} us", h.loop_p99_us)),
                ])
                .style(if lost {
                    Style::default().fg(Color::Red)
                } else {
                    Style::default()
                })
            })
            .collect();
        let bold = Style::default().add_modifier(Modifier::BOLD);
        frame.render_widget(
            Table::new(procs, [Constraint::Length(12); 5])
                .header(Row::new(["process", "state", "rate", "overruns", "work"]).style(bold)),
            parts[0],
        );
        frame.render_widget(
            Table::new(
                robot_rows(r),
                [
                    Constraint::Length(3),
                    Constraint::Length(9),
                    Constraint::Length(9),
                    Constraint::Length(9),
                    Constraint::Length(9),
                    Constraint::Length(9),
                    Constraint::Length(9),
                    Constraint::Fill(1),
                ],
            )
            .header(
                Row::new(["j", "q", "q plan", "error", "q'", "T cmd", "|F|", "servo"]).style(bold),
            ),
            parts[1],
        );
    }
}

/// One frame as text, `width` x `height` cells.
pub fn text(view: &View, now: Instant, width: u16, height: u16) -> String {
    let mut t = Terminal::new(TestBackend::new(width, height)).expect("a test backend");
    t.draw(|f| draw(f, view, now)).expect("drawing into memory");
    let buf = t.backend().buffer();
    let mut out = String::new();
    for y in 0..height {
        let line: String = (0..width)
            .map(|x| buf[(x, y)].symbol().to_string())
            .collect();
        out.push_str(line.trim_end());
        out.push('\n');
    }
    out
}

/// Watches for `for_` and returns one frame as text.
pub async fn once(config: TopConfig, for_: Duration, width: u16, height: u16) -> Result<String> {
    let mut feed = Feed::open(&config.zenoh, &config.keys, &config.tokens).await?;
    tokio::time::sleep(for_).await;
    let mut view = View::default();
    feed.drain(&mut view);
    feed.listener.close().await?;
    Ok(text(&view, Instant::now(), width, height))
}

/// The interactive monitor, until `q`, Ctrl-C or `shutdown`.
pub async fn run(config: TopConfig, shutdown: impl Future<Output = ()>) -> Result<()> {
    use ratatui::crossterm::event::{self, Event, KeyCode, KeyModifiers};
    let mut feed = Feed::open(&config.zenoh, &config.keys, &config.tokens).await?;
    let mut view = View::default();
    let io = |e: std::io::Error| Error::Io {
        path: "terminal".into(),
        source: e,
    };
    let mut terminal = ratatui::try_init().map_err(io)?;
    tokio::pin!(shutdown);
    let result = loop {
        feed.drain(&mut view);
        if let Err(e) = terminal.draw(|f| draw(f, &view, Instant::now())) {
            break Err(io(e));
        }
        tokio::select! {
            () = &mut shutdown => break Ok(()),
            () = tokio::time::sleep(config.refresh) => {}
        }
        match event::poll(Duration::ZERO) {
            Ok(true) => match event::read() {
                Ok(Event::Key(k))
                    if k.code == KeyCode::Char('q')
                        || (k.code == KeyCode::Char('c')
                            && k.modifiers.contains(KeyModifiers::CONTROL)) =>
                {
                    break Ok(());
                }
                Ok(_) => {}
                Err(e) => break Err(io(e)),
            },
            Ok(false) => {}
            Err(e) => break Err(io(e)),
        }
    };
    ratatui::restore();
    feed.listener.close().await?;
    result
}
