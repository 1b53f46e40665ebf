#!/usr/bin/env python3
"""Mutation check of the renderer's tests: removes or recolours each kind of object in
src/sim/render_scene.c's drawing once (wheels, each hull part, kerb colours, road, grass
stripes, wheel stripes), rebuilds test_render and test_racing, runs them and prints which tests
failed and the first messages. The source is restored after each mutation (and at the end).
Every mutation but the wheel stripes' must fail the suite (issue 13).

usage: python3 tools/conformance/mutate_renderer.py [NAME ...]   (from the repository root)
"""
import re
import subprocess
import sys

src = 'src/sim/render_scene.c'
orig = open(src).read()
M = {
 'no wheels': ('        emit_body_poly(r, cam, w->x, w->y, w->angle, box, 4, black);\n', '        (void)box; (void)black;\n'),
 'no hull part 1 (spoiler)': ('    for (int k = 0; k < TQ_CAR_HULL_PARTS; k++) /* the fixtures of car_dynamics.py, in order */\n', '    for (int k = 0; k < TQ_CAR_HULL_PARTS; k++) if (k != 0)\n'),
 'no hull part 2': ('    for (int k = 0; k < TQ_CAR_HULL_PARTS; k++) /* the fixtures of car_dynamics.py, in order */\n', '    for (int k = 0; k < TQ_CAR_HULL_PARTS; k++) if (k != 1)\n'),
 'no hull part 3 (body)': ('    for (int k = 0; k < TQ_CAR_HULL_PARTS; k++) /* the fixtures of car_dynamics.py, in order */\n', '    for (int k = 0; k < TQ_CAR_HULL_PARTS; k++) if (k != 2)\n'),
 'no hull part 4 (rear)': ('    for (int k = 0; k < TQ_CAR_HULL_PARTS; k++) /* the fixtures of car_dynamics.py, in order */\n', '    for (int k = 0; k < TQ_CAR_HULL_PARTS; k++) if (k != 3)\n'),
 'kerbs all white': ('        uint8_t rgb[3] = {trunc_u8(q->rgb[0]), trunc_u8(q->rgb[1]), trunc_u8(q->rgb[2])};\n',
                     '        uint8_t rgb[3] = {trunc_u8(q->rgb[0]), trunc_u8(q->rgb[1]), trunc_u8(q->rgb[2])};\n        if (rgb[0] == 255) rgb[1] = rgb[2] = 255;\n'),
 'kerbs all red': ('        uint8_t rgb[3] = {trunc_u8(q->rgb[0]), trunc_u8(q->rgb[1]), trunc_u8(q->rgb[2])};\n',
                     '        uint8_t rgb[3] = {trunc_u8(q->rgb[0]), trunc_u8(q->rgb[1]), trunc_u8(q->rgb[2])};\n        if (rgb[0] == 255) rgb[1] = rgb[2] = 0;\n'),
 'no road tiles': ('        uint8_t rgb[3] = {trunc_u8(q->rgb[0]), trunc_u8(q->rgb[1]), trunc_u8(q->rgb[2])};\n',
                     '        uint8_t rgb[3] = {trunc_u8(q->rgb[0]), trunc_u8(q->rgb[1]), trunc_u8(q->rgb[2])};\n        if (rgb[0] != 255) continue;\n'),
 'no grass stripes': ('            emit_world_quad_aa(r, &cam, p, grass);\n', '            (void)p; (void)grass;\n'),
 'no wheel stripes': ('        emit_body_poly(r, cam, w->x, w->y, w->angle, st, 4, stripe);\n', '        (void)st; (void)stripe;\n'),
}
only = sys.argv[1:]
for name, (a, b) in M.items():
    if only and name not in only: continue
    assert orig.count(a) == 1, name
    open(src, 'w').write(orig.replace(a, b))
    try:
        subprocess.run(['make', '-j2', 'build/tests/test_render', 'build/tests/test_racing'], check=True, capture_output=True)
        res = []
        for t in ('test_render', 'test_racing'):
            p = subprocess.run(['build/tests/' + t], capture_output=True, text=True)
            failed = [l.split()[-1] for l in p.stdout.splitlines() + p.stderr.splitlines() if l.startswith('[  FAILED  ] test_')]
            errs = [l for l in (p.stdout + p.stderr).splitlines() if l.startswith('ERROR:') or ('found |' in l and min(map(float, re.findall(r'([0-9.]+) (?:found|right)', l))) < 0.7)]
            res.append('%s: %s %s' % (t, ','.join(sorted(set(failed))) or 'PASS', ' | '.join(errs)[:300]))
        print('==', name); print('   ' + '\n   '.join(res))
    finally:
        open(src, 'w').write(orig)
subprocess.run(['make', '-j2', 'build/tests/test_render', 'build/tests/test_racing'], check=True, capture_output=True)
