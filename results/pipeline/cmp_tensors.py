# Compares every checkpoint's tensors (metadata aside) of two out folders' stores.
# usage: /usr/bin/python3 cmp_tensors.py OUT_A OUT_B
import sys, json, struct, os
def tensors(p):
    b = open(p,'rb').read(); n = struct.unpack('<Q', b[:8])[0]; h = json.loads(b[8:8+n]); h.pop('__metadata__', None)
    return {k: b[8+n+v['data_offsets'][0]:8+n+v['data_offsets'][1]] for k, v in h.items()}
a, b = sys.argv[1], sys.argv[2]; bad = 0; n = 0
for dp, dn, fn in os.walk(os.path.join(a, 'store')):
    for f in fn:
        if not f.endswith('.safetensors'): continue
        pa = os.path.join(dp, f); pb = os.path.join(b, os.path.relpath(pa, a)); n += 1
        ta, tb = tensors(pa), tensors(pb)
        if ta != tb: bad += 1; print('differs', pa)
print(f'{n} checkpoints, {bad} with any tensor differing')
