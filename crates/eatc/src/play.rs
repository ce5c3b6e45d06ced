//! `eatc play`: drive a gridworld task by hand in the terminal.
//!
//! Keys: arrows (or `w` `a` `s`, and `D`/`e` for east — lower-case `d` is
//! drop) move/turn, `p` picks up, `d` drops/places, `r` restarts the episode,
//! `q`/Esc/Ctrl-C quits. The screen shows the grid (the agent's 5×5 view
//! highlighted), the last reward, the return, the inventory and the key-step
//! progress.

use anyhow::{bail, Context, Result};
use crossterm::event::{self, Event, KeyCode, KeyEvent, KeyEventKind, KeyModifiers};
use crossterm::style::{
    Color as TermColor, Print, ResetColor, SetBackgroundColor, SetForegroundColor,
};
use crossterm::terminal::{self, Clear, ClearType, EnterAlternateScreen, LeaveAlternateScreen};
use crossterm::{cursor, execute, queue};
use eatc_core::TaskRef;
use eatc_gridworld::{cell_color, Action, Cell, Dir, GridEnv, Pos, SIZE};
use std::io::{IsTerminal, Write};

/// What a key press asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Command {
    /// An environment action.
    Act(Action),
    /// Restart the episode.
    Restart,
    /// Leave.
    Quit,
}

/// The key bindings.
pub fn command_of(key: KeyEvent) -> Option<Command> {
    if key.modifiers.contains(KeyModifiers::CONTROL) && key.code == KeyCode::Char('c') {
        return Some(Command::Quit);
    }
    Some(match key.code {
        KeyCode::Left | KeyCode::Char('a') | KeyCode::Char('A') => {
            Command::Act(Action::Move(Dir::West))
        }
        KeyCode::Right | KeyCode::Char('D') | KeyCode::Char('e') | KeyCode::Char('E') => {
            Command::Act(Action::Move(Dir::East))
        }
        KeyCode::Up | KeyCode::Char('w') | KeyCode::Char('W') => {
            Command::Act(Action::Move(Dir::North))
        }
        KeyCode::Down | KeyCode::Char('s') | KeyCode::Char('S') => {
            Command::Act(Action::Move(Dir::South))
        }
        KeyCode::Char('p') | KeyCode::Char('P') => Command::Act(Action::PickUp),
        KeyCode::Char('d') => Command::Act(Action::Place),
        KeyCode::Char('r') | KeyCode::Char('R') => Command::Restart,
        KeyCode::Char('q') | KeyCode::Char('Q') | KeyCode::Esc => Command::Quit,
        _ => return None,
    })
}

const HELP: &str =
    "move: arrows or w/a/s, D or e = east | p pick up | d drop/place | r restart | q quit";

fn term_color(c: eatc_core::Color) -> TermColor {
    TermColor::Rgb {
        r: c.0,
        g: c.1,
        b: c.2,
    }
}

fn draw(out: &mut impl Write, env: &GridEnv, last: &str) -> Result<()> {
    let s = env.state();
    queue!(out, Clear(ClearType::All), cursor::MoveTo(0, 0))?;
    let a = s.agent();
    for y in (0..SIZE as u8).rev() {
        for x in 0..SIZE as u8 {
            let p = Pos::new(x, y);
            let in_view = p.x.abs_diff(a.x) <= 2 && p.y.abs_diff(a.y) <= 2;
            let c = s.cell(p);
            let (text, fg, bg) = if p == a {
                let arrow = match s.facing() {
                    Dir::West => "@<",
                    Dir::East => "@>",
                    Dir::North => "@^",
                    Dir::South => "@v",
                };
                (
                    arrow.to_string(),
                    TermColor::White,
                    TermColor::Rgb {
                        r: 30,
                        g: 90,
                        b: 220,
                    },
                )
            } else {
                let bg = cell_color(c).map_or(
                    if in_view {
                        TermColor::Rgb {
                            r: 255,
                            g: 236,
                            b: 170,
                        }
                    } else {
                        TermColor::Rgb {
                            r: 235,
                            g: 235,
                            b: 230,
                        }
                    },
                    term_color,
                );
                let g = if c == Cell::Empty {
                    if in_view {
                        " ."
                    } else {
                        "  "
                    }
                } else if c == Cell::Wall {
                    "##"
                } else {
                    c.glyph()
                };
                (format!("{g:<2}"), TermColor::Black, bg)
            };
            queue!(
                out,
                SetBackgroundColor(bg),
                SetForegroundColor(fg),
                Print(text),
                ResetColor
            )?;
        }
        queue!(out, Print("\r\n"))?;
    }
    queue!(out, Print("\r\n"))?;
    for line in env.status_lines() {
        queue!(out, Print(line), Print("\r\n"))?;
    }
    queue!(out, Print(last), Print("\r\n"), Print(HELP), Print("\r\n"))?;
    out.flush()?;
    Ok(())
}

/// Play `task` of `env` interactively until the user quits. Fails at once
/// with an explanation when stdin or stdout is not a terminal.
pub fn run(env: &mut GridEnv, task: TaskRef, dyn_seed: u64) -> Result<()> {
    if !std::io::stdin().is_terminal() || !std::io::stdout().is_terminal() {
        bail!(
            "`eatc play` is interactive and needs a terminal, but stdin or stdout is not a TTY; \
             run it in a terminal (or use `eatc render` to get a picture)"
        );
    }
    terminal::enable_raw_mode().context("cannot switch the terminal to raw mode")?;
    let mut out = std::io::stdout();
    let result = execute!(out, EnterAlternateScreen, cursor::Hide)
        .map_err(anyhow::Error::from)
        .and_then(|()| session(&mut out, env, task, dyn_seed));
    let restore = execute!(out, cursor::Show, LeaveAlternateScreen);
    terminal::disable_raw_mode().context("cannot restore the terminal")?;
    restore?;
    result
}

fn session(out: &mut impl Write, env: &mut GridEnv, task: TaskRef, dyn_seed: u64) -> Result<()> {
    env.reset_with_seed(task, dyn_seed);
    let mut last = String::from("new episode");
    loop {
        draw(out, env, &last)?;
        let Event::Key(key) = event::read()? else {
            continue;
        };
        if key.kind != KeyEventKind::Press {
            continue;
        }
        match command_of(key) {
            Some(Command::Quit) => return Ok(()),
            Some(Command::Restart) => {
                env.reset_with_seed(task, dyn_seed);
                last = "episode restarted".into();
            }
            Some(Command::Act(a)) => {
                let r = env.act(a);
                last = format!("last action {a:?}: reward {:+.3}", r.reward);
                if r.terminated || r.truncated {
                    last.push_str(" | episode over: r restarts, q quits");
                }
            }
            None => last = format!("unbound key ({:?})", key.code),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn key_bindings() {
        let k = |c| KeyEvent::new(c, KeyModifiers::NONE);
        assert_eq!(
            command_of(k(KeyCode::Left)),
            Some(Command::Act(Action::Move(Dir::West)))
        );
        assert_eq!(
            command_of(k(KeyCode::Char('w'))),
            Some(Command::Act(Action::Move(Dir::North)))
        );
        assert_eq!(
            command_of(k(KeyCode::Char('D'))),
            Some(Command::Act(Action::Move(Dir::East)))
        );
        assert_eq!(
            command_of(k(KeyCode::Char('d'))),
            Some(Command::Act(Action::Place))
        );
        assert_eq!(
            command_of(k(KeyCode::Char('p'))),
            Some(Command::Act(Action::PickUp))
        );
        assert_eq!(command_of(k(KeyCode::Char('q'))), Some(Command::Quit));
        assert_eq!(
            command_of(KeyEvent::new(KeyCode::Char('c'), KeyModifiers::CONTROL)),
            Some(Command::Quit)
        );
        assert_eq!(command_of(k(KeyCode::Char('z'))), None);
    }
}
