"""tools/slurm on a real one-node Slurm (munge + slurmctld + slurmd on
localhost, no systemd; recipe in shared/docs/slurm-local.md): submit.sh queues
an array of 3 partitions and a dependent merge job for a small synthetic
dataset; the merged shards hold exactly the samples, bytes and order of a
single-machine run. Exit 77 (skipped) with the reason when Slurm cannot start;
the daemons are torn down in every case."""
import json
import os
import pathlib
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time

from e2e_common import members_by_key

BINARY = os.environ["BEV_BINARY"]
ROOT = pathlib.Path(__file__).resolve().parent.parent
VERSION = "v1.0-mini"
SKIP = 77


def skip(reason):
    print(f"skipped: {reason}")
    sys.exit(SKIP)


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Cluster:
    def __init__(self, tmp):
        self.tmp = tmp
        self.procs = []
        self.env = dict(os.environ)

    def start(self):
        for tool in ("munged", "mungekey", "slurmctld", "slurmd", "sbatch", "sinfo", "scontrol"):
            if not shutil.which(tool) and not os.path.exists(f"/usr/sbin/{tool}"):
                skip(f"{tool} not installed (apt-get install --no-install-recommends munge "
                     "slurmctld slurmd slurm-client)")
        if os.geteuid() != 0:
            skip("the one-node Slurm recipe runs the daemons as root")
        host = socket.gethostname().split(".")[0]
        try:
            loopback = socket.gethostbyname(host) == "127.0.0.1"
        except OSError:
            skip(f"host name {host} does not resolve")
        t = self.tmp
        os.chmod(t, 0o755)
        for d in ("state", "spool", "munge"):
            (t / d).mkdir()
        os.chmod(t / "munge", 0o755)
        key = t / "munge" / "munge.key"
        sock = t / "munge" / "munge.sock"
        subprocess.run(["mungekey", "-c", "-k", str(key)], check=True, capture_output=True)
        self.spawn(["munged", "-F", "--force", f"--socket={sock}", f"--key-file={key}",
                    f"--pid-file={t}/munge/munged.pid", f"--log-file={t}/munge/munged.log",
                    f"--seed-file={t}/munge/munged.seed"])
        for _ in range(50):
            if sock.exists():
                break
            time.sleep(0.1)
        else:
            skip("munged did not create its socket")
        comm = "CommunicationParameters=NoCtldInAddrAny,NoInAddrAny\n" if loopback else ""
        conf = t / "slurm.conf"
        conf.write_text(f"""ClusterName=bevtest
SlurmctldHost={host}
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket={sock}
SlurmctldPort={free_port()}
SlurmdPort={free_port()}
StateSaveLocation={t}/state
SlurmdSpoolDir={t}/spool
SlurmctldPidFile={t}/slurmctld.pid
SlurmdPidFile={t}/slurmd.pid
SlurmctldLogFile={t}/slurmctld.log
SlurmdLogFile={t}/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
MpiDefault=none
ReturnToService=2
MinJobAge=4
SchedulerParameters=batch_sched_delay=0
MailProg=/bin/true
{comm}NodeName={host} NodeAddr=127.0.0.1 CPUs={os.cpu_count()} State=UNKNOWN
PartitionName=debug Nodes={host} Default=YES MaxTime=INFINITE State=UP
""")
        self.env["SLURM_CONF"] = str(conf)
        self.spawn(["slurmctld", "-D", "-f", str(conf)])
        self.spawn(["slurmd", "-D", "-N", host, "-f", str(conf)])
        for _ in range(100):
            state = subprocess.run(["sinfo", "-h", "-o", "%T"], env=self.env, capture_output=True, text=True)
            if state.stdout.strip() == "idle":
                return
            time.sleep(0.2)
        skip("the Slurm node did not become idle within 20 s: " + self.log_tail())

    def spawn(self, argv):
        log = open(self.tmp / (pathlib.Path(argv[0]).name + ".out"), "w")
        self.procs.append(subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, env=self.env))

    def log_tail(self):
        text = ""
        for name in ("slurmctld.log", "slurmd.log", "slurmctld.out", "slurmd.out", "munged.out"):
            path = self.tmp / name
            if path.exists():
                text += f"\n--- {name}\n" + "\n".join(path.read_text().splitlines()[-8:])
        return text

    def stop(self):
        if "SLURM_CONF" in self.env:
            subprocess.run(["scontrol", "shutdown"], env=self.env, capture_output=True, timeout=20)
        for proc in reversed(self.procs):
            if proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
                try:
                    proc.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()


def main():
    tmp = pathlib.Path(tempfile.mkdtemp(prefix="bevforge-slurm-"))
    cluster = Cluster(tmp / "cluster")
    (tmp / "cluster").mkdir()
    try:
        cluster.start()
        data = tmp / "nuscenes"
        subprocess.run([BINARY, "synth", "nuscenes", str(data), "--scenes", "3", "--samples", "2",
                        "--seed", "13", "--version", VERSION], check=True, capture_output=True)
        single = tmp / "single"
        subprocess.run([BINARY, "generate", "nuscenes", "--dataroot", str(data), "--version", VERSION,
                        "--out", str(single), "--quiet", "--format", "shards"], check=True,
                       capture_output=True)
        run_dir = tmp / "run"
        start = time.perf_counter()
        submit = subprocess.run(
            [str(ROOT / "tools/slurm/submit.sh"), "-n", "3", "-o", str(run_dir), "-b", BINARY, "-w",
             "-s", "--cpus-per-task=1", "nuscenes", "--dataroot", str(data), "--version", VERSION],
            env=cluster.env, capture_output=True, text=True, timeout=240)
        elapsed = time.perf_counter() - start
        logs = "".join(f"\n--- {p.name}\n{p.read_text()}" for p in sorted((run_dir / "logs").glob("*")))
        assert submit.returncode == 0, f"{submit.stdout}\n{submit.stderr}{logs}{cluster.log_tail()}"
        print(submit.stdout.strip(), f"({elapsed:.1f} s until the merge job ended)")
        merged, merged_order, _ = members_by_key(run_dir / "merged")
        whole, whole_order, _ = members_by_key(single)
        assert merged_order == whole_order, "Slurm-merged order differs from the single run"
        for key in whole:
            assert merged[key] == whole[key], key
        assert merged.keys() == whole.keys()
        for i in range(3):
            assert (run_dir / f"part-{i}/shards/manifest.json").exists(), i
        print(f"slurm: 3 array tasks + merge reproduce the single run ({len(whole)} samples)")
        return 0
    finally:
        cluster.stop()
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
