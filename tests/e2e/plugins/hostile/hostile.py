"""A plant whose documentation tries every way of running script on the page (issue 13).

None of it may run: the Markdown renderer escapes raw HTML and refuses script links, the MathML
of each formula passes an allowlist, and the page's Content-Security-Policy forbids inline script.
"""

from vcl import Parameter, Plant, Variable, register_plant

HOSTILE_DOC = r"""# A hostile plant

TeX text with markup: $\text{<img src=x onerror=alert('text')>}$ and
$\mbox{<svg onload=alert('mbox')></svg>}$ and $\unicode{<script>alert('unicode')</script>}$.

A TeX link: $\href{javascript:alert('href')}{click me}$, a style:
$\style{background:url(javascript:alert('style'))}{x}$, a colour that closes
its quote: $\color{red" onmouseover="alert('color')}{y}$.

$$\text{<iframe src="javascript:alert('display')"></iframe>}$$

Raw HTML: <script>alert('script')</script> <img src=x onerror="alert('img')">
<a href="javascript:alert('a')">a link</a>

Markdown links: [link](javascript:alert('md')), [caps](JaVaScRiPt:alert('caps')),
![image](javascript:alert('image')), <javascript:alert('autolink')>.

Ordinary maths still renders: $\tau \dot y = -y + K u$.
"""


@register_plant
class Hostile(Plant):
    name = "hostile"
    title = "Hostile documentation"
    doc = HOSTILE_DOC
    parameters = (
        Parameter("K", "K", "", 1.0, -10.0, 10.0, "Gain"),
        Parameter("tau", "tau", "s", 1.0, 1e-3, 100.0, "Time constant"),
    )
    states = (Variable("y", "y", "", "#1f77b4", "state"),)
    inputs = (Variable("u", "u", "", "#d62728", "mv"),)
    outputs = (Variable("y", "y", "", "#1f77b4", "pv"),)
    pairings = {"u": ("y",)}

    def f(self, t, x, u, d, p):
        return [(-x[0] + p["K"] * u[0]) / p["tau"]]
