"""./flock keys (scripts/flock_keys, issue 20): init, add, revoke, show on a
temporary flock. Certificates chain to the flock's identity CA, permissions
and governance are signed by its permissions CA (checked with openssl, as
DDS Security checks them), every private key is 0600 and none of the CA keys
is in a robot's folder; after a revoke the revoked robot's permissions no
longer verify against the flock's permissions CA and everyone else's do.
(That DDS then refuses the revoked robot is dds_security_test's.)"""
import os
import stat
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
KEYS = os.path.join(ROOT, "scripts", "flock_keys")


def keys(*args, ok=True):
    done = subprocess.run([sys.executable, KEYS] + list(args), capture_output=True, text=True)
    if ok:
        assert done.returncode == 0, done.stderr
    return done


def verifies(signed, ca):
    return subprocess.run(["openssl", "smime", "-verify", "-in", signed, "-CAfile", ca, "-out", os.devnull],
                          capture_output=True).returncode == 0


def mode(path):
    return stat.S_IMODE(os.stat(path).st_mode)


@pytest.fixture(scope="module")
def flock(tmp_path_factory):
    if subprocess.run(["which", "openssl"], capture_output=True).returncode != 0:
        pytest.skip("the openssl command is missing (make deps installs it)")
    d = str(tmp_path_factory.mktemp("keys") / "flock")
    keys("init", d, "--flock", "test")
    for robot in ["robot1", "robot2", "robot3"]:
        keys("add", d, robot)
    return d


def test_robots_folders_are_whole_and_chain_to_the_flocks_cas(flock):
    for robot in ["robot1", "robot2", "robot3"]:
        r = os.path.join(flock, "robots", robot)
        assert sorted(os.listdir(r)) == sorted(["identity_ca.pem", "permissions_ca.pem", "governance.p7s", "cert.pem",
                                                "key.pem", "permissions.p7s", "permissions.xml"])
        done = subprocess.run(["openssl", "verify", "-CAfile", os.path.join(r, "identity_ca.pem"),
                               os.path.join(r, "cert.pem")], capture_output=True, text=True)
        assert done.returncode == 0, done.stdout + done.stderr
        subject = subprocess.run(["openssl", "x509", "-in", os.path.join(r, "cert.pem"), "-noout", "-subject",
                                  "-nameopt", "RFC2253"], capture_output=True, text=True).stdout
        assert "CN=%s," % robot in subject
        assert verifies(os.path.join(r, "permissions.p7s"), os.path.join(r, "permissions_ca.pem"))
        assert verifies(os.path.join(r, "governance.p7s"), os.path.join(r, "permissions_ca.pem"))
        xml = open(os.path.join(r, "permissions.xml")).read()
        # It may publish only in its own partition; it reads them all.
        assert "<partition>%s</partition>" % robot in xml and xml.count("<partition>") == 2
        assert mode(os.path.join(r, "key.pem")) == 0o600
        assert not any(f.endswith(".key") for f in os.listdir(r)), "a CA key in a robot's folder"


def test_ca_keys_are_private_and_governance_refuses_strangers(flock):
    for name in ["identity_ca.key", "permissions_ca.key"]:
        assert mode(os.path.join(flock, "ca", name)) == 0o600
    assert mode(os.path.join(flock, "ca")) == 0o700
    gov = open(os.path.join(flock, "governance.xml")).read()
    assert "<allow_unauthenticated_participants>false</allow_unauthenticated_participants>" in gov
    assert "<rtps_protection_kind>ENCRYPT_WITH_ORIGIN_AUTHENTICATION</rtps_protection_kind>" in gov
    assert "<enable_write_access_control>true</enable_write_access_control>" in gov


def test_bad_input_is_refused_with_a_reason(flock, tmp_path):
    assert keys("add", flock, "robot1", ok=False).returncode == 2  # enrolled already
    assert keys("add", flock, "robot*", ok=False).returncode == 2  # a wildcard would be a partition for all
    assert keys("add", flock, "robot4\n", ok=False).returncode == 2  # a name is the whole argument
    assert keys("revoke", flock, "robot7", ok=False).returncode == 2
    done = keys("add", str(tmp_path / "nothing"), "robot1", ok=False)
    assert done.returncode == 2 and "not a flock folder" in done.stderr
    assert keys("init", flock, ok=False).returncode == 2  # never replaces a flock's CAs


def test_revoke_reissues_everyone_elses_permissions_under_a_new_ca(flock, tmp_path):
    old = str(tmp_path / "robot3_before")
    subprocess.run(["cp", "-a", os.path.join(flock, "robots", "robot3"), old], check=True)
    old_ca = open(os.path.join(flock, "permissions_ca.pem")).read()
    keys("revoke", flock, "robot3")
    assert not os.path.exists(os.path.join(flock, "robots", "robot3"))
    new_ca = os.path.join(flock, "permissions_ca.pem")
    assert open(new_ca).read() != old_ca
    assert not verifies(os.path.join(old, "permissions.p7s"), new_ca), "the revoked robot's permissions still verify"
    for robot in ["robot1", "robot2"]:
        r = os.path.join(flock, "robots", robot)
        assert verifies(os.path.join(r, "permissions.p7s"), new_ca)
        assert open(os.path.join(r, "permissions_ca.pem")).read() == open(new_ca).read()
        assert verifies(os.path.join(r, "governance.p7s"), new_ca)
    shown = keys("show", flock).stdout
    assert "robot3" in shown and "revoked" in shown and "generation 2" in shown
    # A revoked name is never enrolled again: a grant for CN=robot3 would let its old key back in.
    done = keys("add", flock, "robot3", ok=False)
    assert done.returncode == 2 and "revoked" in done.stderr
    keys("add", flock, "robot3b")
    assert verifies(os.path.join(flock, "robots", "robot3b", "permissions.p7s"), new_ca)
