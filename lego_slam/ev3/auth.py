# ruff: noqa: UP031, UP032
# This file also runs ON the EV3 brick (ev3dev-stretch: Python 3.5): no f-strings, no
# ``from __future__ import annotations``, no dataclasses, standard library only.
"""The shared token of the laptop ↔ brick link: the token file and the HMAC challenge–response.

The brick accepts a laptop only if it proves it knows the token: after the
laptop's HELLO the brick sends a random ``nonce`` (CHALLENGE), the laptop
answers ``HMAC-SHA256(token, nonce)`` (AUTH), the brick compares it in
constant time (:func:`hmac.compare_digest`).  The token never crosses the
network.

The token is a line of hex in a file, by default
``~/.config/lego-slam/ev3.token`` (``$XDG_CONFIG_HOME`` respected), or the
file named by the environment variable ``LEGO_SLAM_EV3_TOKEN_FILE``, or an
explicit ``--token-file``.  The brick program creates it on its first run
(mode 0600, atomically); copy it to the laptop (``docs/robot.md``).

Examples
--------
>>> nonce = bytes(range(32))
>>> answer = response(b"secret token", nonce)
>>> len(answer), verify(b"secret token", nonce, answer), verify(b"other", nonce, answer)
(32, True, False)
"""

import binascii
import errno
import hashlib
import hmac
import os

try:
    import secrets
except ImportError:  # Python 3.5 on the brick: secrets is 3.6+, os.urandom is what it wraps
    secrets = None

TOKEN_ENV = "LEGO_SLAM_EV3_TOKEN_FILE"
NONCE_SIZE = 32
RESPONSE_SIZE = 32  # SHA-256
MIN_TOKEN_LENGTH = 16  # characters of the token file's line


class TokenError(ValueError):
    """A token file that is missing, unreadable or too short (the message names the file)."""


def random_bytes(n):
    """``n`` cryptographically random bytes (``secrets`` where it exists, else ``os.urandom``)."""
    return secrets.token_bytes(n) if secrets is not None else os.urandom(n)


def new_nonce():
    """A fresh challenge for one connection."""
    return random_bytes(NONCE_SIZE)


def response(token, nonce):
    """The laptop's answer to ``nonce``: ``HMAC-SHA256(token, nonce)``, 32 bytes."""
    return hmac.new(token, nonce, hashlib.sha256).digest()


def verify(token, nonce, answer):
    """Whether ``answer`` is the right response to ``nonce`` (constant-time comparison)."""
    return hmac.compare_digest(response(token, nonce), bytes(answer))


def default_token_path():
    """``$LEGO_SLAM_EV3_TOKEN_FILE``, else ``$XDG_CONFIG_HOME/lego-slam/ev3.token`` (``~/.config``)."""
    explicit = os.environ.get(TOKEN_ENV)
    if explicit:
        return os.path.abspath(os.path.expanduser(explicit))
    config = os.environ.get("XDG_CONFIG_HOME") or os.path.join(os.path.expanduser("~"), ".config")
    return os.path.join(config, "lego-slam", "ev3.token")


def read_token(path):
    """The token in ``path`` (bytes of its first line).

    Raises
    ------
    TokenError
        The file is missing, unreadable or holds fewer than ``MIN_TOKEN_LENGTH`` characters.
    """
    try:
        with open(path, "rb") as f:
            line = f.read(4096).strip().split(b"\n")[0].strip()
    except OSError as exc:
        if exc.errno == errno.ENOENT:
            raise TokenError(
                "%s: no token file (start the brick program once to create it, then copy it here)" % path
            ) from None
        raise TokenError("%s: cannot read the token (%s)" % (path, exc.strerror or exc)) from None
    if len(line) < MIN_TOKEN_LENGTH:
        raise TokenError(
            "%s: the token is %d characters, at least %d are needed" % (path, len(line), MIN_TOKEN_LENGTH)
        )
    return line


def load_or_create_token(path):
    """``(token, created)``: the token in ``path``, creating the file (mode 0600) if it does not exist.

    The new file is written beside its final name and linked into place, so a
    reader never sees half a token and an existing token is never overwritten.
    """
    try:
        return read_token(path), False
    except TokenError:
        if os.path.exists(path):
            raise
    folder = os.path.dirname(os.path.abspath(path))
    try:
        os.makedirs(folder, 0o700)
    except OSError as exc:
        if exc.errno != errno.EEXIST:
            raise TokenError("%s: cannot create the folder (%s)" % (folder, exc.strerror or exc)) from None
    token = binascii.hexlify(random_bytes(32))
    tmp = "%s.%d.tmp" % (path, os.getpid())
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        try:
            os.write(fd, token + b"\n")
            os.fsync(fd)
        finally:
            os.close(fd)
        try:
            os.link(tmp, path)
        except OSError as exc:
            if exc.errno != errno.EEXIST:
                raise
            return read_token(path), False  # another program created it first: use theirs
    except OSError as exc:
        raise TokenError("%s: cannot create the token file (%s)" % (path, exc.strerror or exc)) from None
    finally:
        try:
            os.unlink(tmp)
        except OSError:
            pass
    return token, True
