#!/usr/bin/env python3
"""Where the control tick's instructions go: reads QEMU's `-d exec,nochain -singlestep` trace
(one line per executed instruction) on stdin, counts the instructions executed inside
`control_tick` (from its entry until the PC is back in the SysTick handler) and attributes them
to source files and lines via `objdump -d -l` of the ELF; memcpy/memset (the symbols named
mem*/aeabi_mem*) are also attributed to the line that called them. Prints instructions per tick
for every replayed case and the breakdown of one (default 1 = FD K=4).
usage: profile.py ELF [CASE] < trace"""
import collections, re, subprocess, sys

elf = sys.argv[1]
syms = subprocess.run(['arm-none-eabi-nm', '-C', '-S', elf], capture_output=True, text=True).stdout
tick = systick = paint = None
mem_ranges = []
for line in syms.splitlines():
    p = line.split(maxsplit=3)
    if len(p) == 4 and 'maglev_mcu::tick::control_tick' in p[3]:
        tick = int(p[0], 16)
    if len(p) == 4 and re.search(r'mem(cpy|set|move)|aeabi_mem', p[3]):
        mem_ranges.append((int(p[0], 16), int(p[0], 16) + int(p[1], 16)))
    if len(p) == 4 and 'maglev_mcu::board::paint_stack' in p[3]:
        paint = int(p[0], 16)
    if len(p) == 4 and p[3] == 'SysTick':
        systick = (int(p[0], 16), int(p[0], 16) + int(p[1], 16))
if tick is None or systick is None or paint is None:
    sys.exit('profile: control_tick, SysTick or paint_stack not found in ' + elf)
locs, loc = {}, '?'
dis = subprocess.run(['arm-none-eabi-objdump', '-d', '-l', elf], capture_output=True, text=True).stdout
for line in dis.splitlines():
    m = re.match(r'^(/\S+):(\d+)', line)
    if m:
        path = m.group(1)
        for pre in (r'^.*/rustlib/src/rust/library/', r'^.*/registry/src/[^/]+/', r'^.*/firmware/mcu/\.\./\.\./', r'^/work/main/'):
            path = re.sub(pre, '', path)
        loc = path + ':' + m.group(2)
        continue
    m = re.match(r'^\s+([0-9a-f]+):\t', line)
    if m:
        locs[int(m.group(1), 16)] = loc
pc_re = re.compile(r'\[[0-9a-f]{8}/([0-9a-f]{8})/')
# The image replays its cases one after the other (FD K=2, 4, 8, then classic K=2, 4, 8) and
# calls board::paint_stack (never inlined) before each: its entry starts a case.
want_case = int(sys.argv[2]) if len(sys.argv) > 2 else 1
cases = []   # per case: [ticks, instructions]
inside, caller, n = False, '?', 0
by_file, by_line, builtins_by_caller = collections.Counter(), collections.Counter(), collections.Counter()
by_pc = collections.Counter()
for line in sys.stdin:
    m = pc_re.search(line)
    if not m:
        continue
    pc = int(m.group(1), 16)
    in_systick = systick[0] <= pc < systick[1]
    if pc == paint:
        cases = [c for c in cases if c[0]] + [[0, 0]]
    if pc == tick and cases:
        cases[-1][0] += 1
        inside = True
    elif in_systick:
        inside = False
    if not inside:
        continue
    cases[-1][1] += 1
    if len([c for c in cases if c[0]]) - 1 != want_case:
        continue
    n += 1
    by_pc[pc] += 1
    l = locs.get(pc, '?')
    by_line[l] += 1
    by_file[l.rsplit(':', 1)[0]] += 1
    if any(a <= pc < b for a, b in mem_ranges):
        builtins_by_caller[caller] += 1
    else:
        caller = l
cases = [c for c in cases if c[0]]
names = ['FD K=2', 'FD K=4', 'FD K=8', 'classic K=2', 'classic K=4', 'classic K=8']
for i, (t, c) in enumerate(cases):
    name = names[i] if i < len(names) else f'case {i}'
    print(f'profile: case {i} ({name}): {t} ticks, {c / max(t, 1):.0f} instructions per control tick')
if want_case >= len(cases) or not cases[want_case][0]:
    sys.exit('profile: no such case')
ticks = cases[want_case][0]
print(f'breakdown of case {want_case} ({names[want_case] if want_case < len(names) else want_case}), per tick:')
print('by file (per tick, share):')
for k, v in by_file.most_common(15):
    print(f'  {v / ticks:7.0f}  {100 * v / n:5.1f} %  {k}')
print('memcpy/memset by calling line (per tick):')
for k, v in builtins_by_caller.most_common(10):
    print(f'  {v / ticks:7.0f}  {k}')
print('hottest lines (per tick):')
for k, v in by_line.most_common(int(__import__("os").environ.get("PROFILE_LINES", "15"))):
    print(f'  {v / ticks:7.0f}  {k}')

# PROFILE_FUNCS=N: also the N functions with the most instructions *inclusive* of what was
# inlined into them (each instruction counted once for every function of its inline chain,
# `addr2line -i -f`), e.g. `GapLaw::step` with its preview and observers.
nf = int(__import__("os").environ.get("PROFILE_FUNCS", "0"))
dump = __import__("os").environ.get("PROFILE_PCS")
if dump:
    with open(dump, 'w') as f:
        for a, c in sorted(by_pc.items()):
            f.write(f'{a:08x} {c / ticks:.3f}\n')
if nf:
    pcs = sorted(by_pc)
    out = subprocess.run(['arm-none-eabi-addr2line', '-e', elf, '-i', '-f', '-C', '-a'] + [hex(a) for a in pcs],
                         capture_output=True, text=True).stdout
    incl, cur, chain = collections.Counter(), None, set()
    def flush():
        for f in chain:
            incl[f] += by_pc[cur]
    lines = out.splitlines()
    i = 0
    while i < len(lines):
        if lines[i].startswith('0x'):
            if cur is not None:
                flush()
            cur, chain = int(lines[i], 16), set()
            i += 1
            continue
        f = re.sub(r'::h[0-9a-f]{16}$', '', lines[i])
        f = re.sub(r'<.*?>', '<>', f) if len(f) > 120 else f
        chain.add(f)
        i += 2
    if cur is not None:
        flush()
    print('functions, inclusive of what was inlined into them (per tick):')
    for k, v in incl.most_common(nf):
        print(f'  {v / ticks:7.0f}  {k}')
