"""A one-node Slurm cluster on this machine (munged, slurmctld, slurmd; no accounting database), for trying
`jedi ablate --launcher slurm` and for its test. Needs root and Debian's slurmctld, slurmd, slurm-client and munge:

    sudo apt-get install slurmctld slurmd slurm-client munge
    sudo python -m tools.faults.slurm_local start runs/slurm     # prints the SLURM_CONF to export
    export SLURM_CONF=$PWD/runs/slurm/slurm.conf
    jedi ablate --launcher slurm --gpus-per-cell 0 --cpus-per-cell 1 --variants jedi --games Pong --seeds 1-2 \
        --base configs/debug.yaml
    sudo python -m tools.faults.slurm_local stop runs/slurm

Everything lives in the directory: the config, the daemons' state, spool, logs, pid files and munge's key and
socket; the daemons listen on free ports, so a second cluster (another directory) does not collide.
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

DAEMONS = ("munged", "slurmctld", "slurmd")
START_TIMEOUT_S = 60.0
CONFIG = """ClusterName=jedilocal
SlurmctldHost={host}
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket={dir}/munge/munge.sock
CredType=cred/munge
SlurmctldPort={ctld_port}
SlurmdPort={slurmd_port}
StateSaveLocation={dir}/state
SlurmdSpoolDir={dir}/spool
SlurmctldPidFile={dir}/slurmctld.pid
SlurmdPidFile={dir}/slurmd.pid
SlurmctldLogFile={dir}/log/slurmctld.log
SlurmdLogFile={dir}/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
SwitchType=switch/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
SlurmctldTimeout=30
SlurmdTimeout=30
InactiveLimit=0
MinJobAge=300
KillWait=30
JobRequeue=1
NodeName={host} CPUs={cpus} RealMemory={mem_mb} State=UNKNOWN
PartitionName=debug Nodes={host} Default=YES MaxTime=INFINITE State=UP
"""


def unavailable() -> str | None:
    """Why a one-node cluster cannot start here (not root, a daemon or client missing), or None."""
    if os.geteuid() != 0:
        return "the Slurm daemons need root"
    missing = [name for name in (*DAEMONS, "sbatch", "squeue", "scancel", "sinfo") if not shutil.which(name)]
    if missing:
        return f"not installed: {', '.join(missing)} (apt-get install slurmctld slurmd slurm-client munge)"
    return None


def free_port() -> int:
    """A TCP port nothing listens on now."""
    with socket.socket() as s:
        s.bind(("", 0))
        return s.getsockname()[1]


def memory_mb() -> int:
    """90% of this machine's memory in MB (slurmd drains a node whose RealMemory exceeds what it finds)."""
    with open("/proc/meminfo") as f:
        total_kb = int(next(line for line in f if line.startswith("MemTotal")).split()[1])
    return int(total_kb / 1024 * 0.9)


def config_path(directory: Path) -> Path:
    """The cluster's slurm.conf (export it as SLURM_CONF)."""
    return directory / "slurm.conf"


def start(directory: Path) -> Path:
    """Start munged, slurmctld and slurmd with everything under `directory`; return the config once the node is idle."""
    reason = unavailable()
    if reason:
        raise RuntimeError(f"no local Slurm: {reason}")
    directory = directory.resolve()
    for sub in ("munge", "state", "spool", "log"):
        (directory / sub).mkdir(parents=True, exist_ok=True)
    (directory / "munge").chmod(0o700)
    key = directory / "munge" / "munge.key"
    if not key.exists():
        key.write_bytes(os.urandom(1024))
        key.chmod(0o400)
    host = socket.gethostname().split(".")[0]
    conf = config_path(directory)
    conf.write_text(CONFIG.format(host=host, dir=directory, ctld_port=free_port(), slurmd_port=free_port(),
                                  cpus=os.cpu_count(), mem_mb=memory_mb()))
    munge = directory / "munge"
    subprocess.run(["munged", "--force", f"--socket={munge}/munge.sock", f"--key-file={key}", f"--pid-file={munge}/munged.pid",
                    f"--seed-file={munge}/seed", f"--log-file={directory}/log/munged.log"], check=True)
    env = {**os.environ, "SLURM_CONF": str(conf)}
    subprocess.run(["slurmctld", "-f", str(conf)], check=True, env=env)
    subprocess.run(["slurmd", "-f", str(conf)], check=True, env=env)
    deadline = time.monotonic() + START_TIMEOUT_S
    while time.monotonic() < deadline:
        out = subprocess.run(["sinfo", "--noheader", "--format=%T"], capture_output=True, text=True, env=env)
        if out.returncode == 0 and out.stdout.strip() == "idle":
            return conf
        time.sleep(0.5)
    stop(directory)
    raise RuntimeError(f"the local Slurm node was not idle after {START_TIMEOUT_S:.0f} s: see {directory}/log")


def stop(directory: Path) -> None:
    """Stop the cluster's daemons (SIGTERM, then SIGKILL after 10 s)."""
    directory = directory.resolve()
    pids = []
    for pid_file in (directory / "slurmd.pid", directory / "slurmctld.pid", directory / "munge" / "munged.pid"):
        try:
            pids.append(int(pid_file.read_text().split()[0]))
        except (FileNotFoundError, ValueError, IndexError):
            continue
    for pid in pids:
        try:
            os.kill(pid, signal.SIGTERM)
        except ProcessLookupError:
            pass
    deadline = time.monotonic() + 10
    for pid in pids:
        while time.monotonic() < deadline and os.path.exists(f"/proc/{pid}") and not zombie(pid):
            time.sleep(0.1)
        if os.path.exists(f"/proc/{pid}") and not zombie(pid):
            os.kill(pid, signal.SIGKILL)


def zombie(pid: int) -> bool:
    """Whether the process has exited and waits to be reaped."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] == "Z"
    except (FileNotFoundError, IndexError):
        return True


def main(argv: list[str]) -> int:
    """`start DIR` or `stop DIR`."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("action", choices=("start", "stop"))
    p.add_argument("directory", type=Path)
    args = p.parse_args(argv)
    if args.action == "stop":
        stop(args.directory)
        return 0
    try:
        conf = start(args.directory)
    except (RuntimeError, subprocess.CalledProcessError) as e:
        print(f"slurm_local: {e}", file=sys.stderr)
        return 1
    print(f"export SLURM_CONF={conf}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
