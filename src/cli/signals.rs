//! Ctrl-C and SIGTERM: a flag the long loops poll, so that runs stop cleanly and children are told.

use std::sync::atomic::{AtomicBool, Ordering};

static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    STOP.store(true, Ordering::SeqCst);
}

/// Installs the handling of SIGINT and SIGTERM: call it before any thread that should not see them
/// is started (the DDS participant's event loops). The two signals are blocked in the calling
/// thread, so every thread started after it inherits the mask, and one thread of their own waits
/// for them with `sigwait` and sets the flag. A signal delivered to a thread in a system call
/// interrupts it (EINTR): RustDDS's event loop, interrupted so in `epoll_wait`, stopped for good and
/// the DEM's last message (ABORTED) was lost in about half the runs. The handler stays installed
/// for a thread that still has them unblocked (one started before this call).
pub fn install() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // SAFETY: the handler only stores to an atomic, which is async-signal-safe; the set is
        // initialised by sigemptyset before use and pthread_sigmask only changes this thread's mask.
        let set = unsafe {
            libc::signal(libc::SIGINT, on_signal as *const () as libc::sighandler_t);
            libc::signal(libc::SIGTERM, on_signal as *const () as libc::sighandler_t);
            let mut set: libc::sigset_t = std::mem::zeroed();
            libc::sigemptyset(&mut set);
            libc::sigaddset(&mut set, libc::SIGINT);
            libc::sigaddset(&mut set, libc::SIGTERM);
            libc::pthread_sigmask(libc::SIG_BLOCK, &set, std::ptr::null_mut());
            set
        };
        let waiter = std::thread::Builder::new()
            .name("signals".into())
            .spawn(move || loop {
                let mut sig: libc::c_int = 0;
                // SAFETY: sigwait on a valid set of signals blocked in this thread (inherited).
                if unsafe { libc::sigwait(&set, &mut sig) } == 0 {
                    STOP.store(true, Ordering::SeqCst);
                }
            });
        if let Err(e) = waiter {
            tracing::warn!("cannot start the signal thread ({e}); Ctrl-C may stop a node abruptly");
        }
    });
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
