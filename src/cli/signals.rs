//! Ctrl-C and SIGTERM: a flag the long loops poll, so that runs stop cleanly and children are told.

use std::sync::atomic::{AtomicBool, Ordering};

static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    STOP.store(true, Ordering::SeqCst);
}

/// Installs the handler for SIGINT and SIGTERM.
pub fn install() {
    // SAFETY: the handler only stores to an atomic, which is async-signal-safe.
    unsafe {
        libc::signal(libc::SIGINT, on_signal as *const () as libc::sighandler_t);
        libc::signal(libc::SIGTERM, on_signal as *const () as libc::sighandler_t);
    }
}

/// Lets a write to a closed pipe end the process as it ends `cat` (SIGPIPE's default action)
/// instead of as the error that `println!` turns into a panic: `dumpsim bench dem | head -1`.
/// Not for the commands that start node processes or are one: they keep the error, which their
/// own handling reports, and tell their children before they stop.
pub fn default_sigpipe() {
    // SAFETY: restoring a signal's default disposition; no handler runs.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

/// True once a stop was asked for.
pub fn stop_requested() -> bool {
    STOP.load(Ordering::SeqCst)
}

/// Sends SIGTERM to a child process that has not been reaped. A child whose exit status has been
/// collected (by `try_wait` or `wait`) is left alone: its pid is free and may by now belong to
/// another process.
pub fn terminate(child: &mut std::process::Child) {
    if !matches!(child.try_wait(), Ok(None)) {
        return;
    }
    // SAFETY: plain kill(2). The child was running at `try_wait` above and is not reaped: a pid is
    // reused only after its zombie has been waited for, which only this handle does, so the pid is
    // still this child's (at worst a zombie, for which the signal is harmless).
    unsafe {
        libc::kill(child.id() as libc::pid_t, libc::SIGTERM);
    }
}

/// The lowest CPU this process may run on (0 if it cannot be read).
pub fn first_allowed_cpu() -> usize {
    // SAFETY: a zeroed cpu_set_t is a valid empty set; sched_getaffinity fills it.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) == 0 {
            for cpu in 0..libc::CPU_SETSIZE as usize {
                if libc::CPU_ISSET(cpu, &set) {
                    return cpu;
                }
            }
        }
    }
    0
}

/// Makes a command's process run on `cpu` only (applied between fork and exec).
pub fn pin_to_cpu(cmd: &mut std::process::Command, cpu: usize) {
    use std::os::unix::process::CommandExt;
    // SAFETY: the closure only calls sched_setaffinity, which is async-signal-safe; a failure leaves
    // the child unpinned, which is harmless.
    unsafe {
        cmd.pre_exec(move || {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            libc::CPU_SET(cpu, &mut set);
            libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set);
            Ok(())
        });
    }
}
