# The report with what differs between two runs of the same code masked: the commit, the
# jobs' compute times, the GNS/MPM timing table and the timing chart's values.
import re, sys
t = open(sys.argv[1], encoding='utf-8').read()
t = re.sub(r'commit <code>[^<]*</code>', 'commit <code>C</code>', t)
t = re.sub(r'(<tr><td>[a-z]+</td>(?:<td>\d+</td>){4}<td>)[^<]*(</td></tr>)', r'\1T\2', t)  # compute time column
t = re.sub(r'<table class="timing">.*?</table>\n<p>The coarse MPM[^<]*</p>', 'TIMING', t, flags=re.S)
t = re.sub(r'"(gns_ms_per_step|mpm_ms_per_frame)":[0-9.e+-]+', r'"\1":T', t)
sys.stdout.write(t)
