"""Test helper (not a test module): copies of an FMU archive with members changed."""
import zipfile


def rezip(src, dst, replace):
    """A copy of the FMU ``src`` at ``dst`` with members replaced ({name: bytes}) or left out
    ({name: None}); every other member as it is. Returns ``dst``."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            if item.filename not in replace:
                zout.writestr(item, zin.read(item))
            elif replace[item.filename] is not None:
                zout.writestr(item, replace[item.filename])
    return dst
