"""An external signer for the tests, standing for a CI secret store's signing step: the
private key file is named by $SIGNER_KEY_FILE (as a CI job would mount a secret), the
message comes on stdin, the signature goes to stdout as hex."""

import os
import sys
from pathlib import Path

import nacl.signing

lines = [ln for ln in Path(os.environ["SIGNER_KEY_FILE"]).read_text().splitlines()
         if ln.strip() and not ln.startswith("#")]
key = nacl.signing.SigningKey(bytes.fromhex(lines[0]))
sys.stdout.write(key.sign(sys.stdin.buffer.read()).signature.hex() + "\n")
