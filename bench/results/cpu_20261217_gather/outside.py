import h5py, numpy as np, glob, sys, os
base = sys.argv[1]
def frame_at(name, t):
    fs = sorted(glob.glob(f'{base}/configs/{name}/frames/*.h5'))
    best = None
    for f in fs:
        with h5py.File(f, 'r') as h:
            tt = float(h.attrs['time']) if 'time' in h.attrs else None
        if tt is None: continue
        if best is None or abs(tt - t) < abs(best[1] - t): best = (f, tt)
    return best
def load(f):
    with h5py.File(f, 'r') as h:
        g = h['fluid']; return g['position'][:], g['level'][:], g['velocity'][:]
vox = 0.4  # h_L / 2 of the paper scenes (dx_L = 0.4 m, h_L = 0.8 m)
for t in [0.5, 0.75, 1.0]:
    ref = frame_at('high_res', t)
    if ref is None: print('no high_res frames'); break
    xr, _, _ = load(ref[0])
    occ = set(map(tuple, np.floor(xr / vox).astype(int)))
    dil = set()
    for c in occ:
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                for dz in (-1, 0, 1): dil.add((c[0]+dx, c[1]+dy, c[2]+dz))
    for name in sorted(os.listdir(f'{base}/configs')):
        fr = frame_at(name, t)
        if fr is None: continue
        x, lv, v = load(fr[0])
        cells = np.floor(x / vox).astype(int)
        out = np.array([tuple(c) not in dil for c in cells])
        sp = np.linalg.norm(v, axis=1)
        print(f't {t:.2f} ({fr[1]:.3f}) {name:18s} n {len(x):6d} fine {int((lv==1).sum()):6d} outside {int(out.sum()):5d} (fine {int((out & (lv==1)).sum())}) faster than 17 m/s {int((sp>17).sum())} max y {x[:,1].max():.1f}')
